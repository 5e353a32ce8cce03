"""Every goal predicate on hand-built true and false states."""

from __future__ import annotations

from bus.sim_messages import Scene
from tasks.base import Episode, StepRecord
from tasks.langtable import ClusterGoal, PushPairGoal, SortGoal, clustered, sorted_into_corners
from tasks.planning import CenterClear, MaxHeight, NoTouch, constraint_holds, stacked
from tasks.qa import feasible, relation_holds, side_of
from tasks.suites import all_tasks
from tasks.tests.factory import obj, observation
from tasks.tidy import TidyGoal, tidied

TASKS = all_tasks()


def _episode(task_id: str, goal: object, constraints=()) -> Episode:
    return Episode(
        task_id, 0, "test", Scene(objects=[]), "", goal, 10, constraints=list(constraints)
    )


def _record(*observations) -> list[StepRecord]:
    return [StepRecord("step", True, "", o) for o in observations]


def test_grasp_needs_the_target_in_the_gripper():
    task = TASKS["p1"]
    from tasks.planning import GraspGoal

    ep = _episode("p1", GraspGoal(2))
    start = observation(obj(1), obj(2, "green", 0.1))
    assert task.success(ep, start, _record(observation(obj(1), obj(2, "green", held=True))))
    assert not task.success(ep, start, _record(observation(obj(1, held=True), obj(2, "green"))))
    assert not task.success(ep, start, [])


def test_stack_needs_rest_on_bottom_and_not_held():
    on = observation(obj(1, "white", z=0.06, on=2), obj(2, "red"))
    held = observation(obj(1, "white", z=0.06, on=2, held=True), obj(2, "red"))
    apart = observation(obj(1, "white", x=0.2), obj(2, "red"))
    assert stacked(on, 1, 2)
    assert not stacked(held, 1, 2)
    assert not stacked(apart, 1, 2)


def test_place_tolerances_corner_and_center():
    from tasks.planning import PlaceGoal

    task = TASKS["l1"]
    start = observation(obj(1))
    near = observation(obj(1, x=-0.32 + 0.079, y=0.22))
    far = observation(obj(1, x=-0.32 + 0.081, y=0.22))
    ep = _episode("l1", PlaceGoal(1, "top_left"))
    assert task.success(ep, start, _record(near))
    assert not task.success(ep, start, _record(far))
    center = _episode("l1", PlaceGoal(1, "center"))
    assert task.success(center, start, _record(observation(obj(1, x=0.099))))
    assert not task.success(center, start, _record(observation(obj(1, x=0.101))))


def test_block_to_block_threshold():
    task = TASKS["t1"]
    ep = _episode("t1", PushPairGoal("top_right", mover=1, partner=2))
    start = observation(obj(1, x=0.3), obj(2))
    assert task.success(ep, start, _record(observation(obj(1, x=0.049), obj(2))))
    assert not task.success(ep, start, _record(observation(obj(1, x=0.051), obj(2))))


def test_sorted_into_corners_needs_one_corner_per_colour():
    good = observation(
        obj(1, "red", -0.32, 0.22), obj(2, "red", -0.27, 0.2), obj(3, "blue", 0.32, -0.22)
    )
    split_colour = observation(
        obj(1, "red", -0.32, 0.22), obj(2, "red", 0.32, 0.22), obj(3, "blue", 0.32, -0.22)
    )
    shared_corner = observation(obj(1, "red", -0.32, 0.22), obj(2, "blue", -0.30, 0.20))
    assert sorted_into_corners(good, ["red", "blue"])
    assert not sorted_into_corners(split_colour, ["red", "blue"])
    assert not sorted_into_corners(shared_corner, ["red", "blue"])
    assert TASKS["t2"].success(_episode("t2", SortGoal(["red", "blue"])), good, [])


def test_one_side_together_clusters_and_leaves_the_other_side():
    task = TASKS["t3"]
    start = observation(obj(1, x=-0.3), obj(2, x=-0.1, y=0.1), obj(3, x=0.2))
    ep = _episode("t3", ClusterGoal("left", [1, 2], [3]))
    together = observation(obj(1, x=-0.2), obj(2, x=-0.16), obj(3, x=0.2))
    right_moved = observation(obj(1, x=-0.2), obj(2, x=-0.16), obj(3, x=0.26))
    assert clustered(together, [1, 2])
    assert task.success(ep, start, _record(together))
    assert not task.success(ep, start, _record(right_moved))
    assert not task.success(ep, start, [])


def test_tidy_needs_every_object_in_its_receptacle():
    bin_, tray = obj(3, "blue", 0.2, kind="receptacle"), obj(4, "gray", -0.2, kind="receptacle")
    done = observation(obj(1, on=3, kind="object"), obj(2, on=4, kind="object"), bin_, tray)
    wrong = observation(obj(1, on=4, kind="object"), obj(2, on=4, kind="object"), bin_, tray)
    pile = observation(obj(1, on=3, kind="object"), obj(2, on=1, kind="object"), bin_, tray)
    assert tidied(done, {1: 3, 2: 4})
    assert not tidied(wrong, {1: 3, 2: 4})
    assert tidied(pile, {1: 3, 2: 3})
    assert TASKS["ty"].success(_episode("ty", TidyGoal({1: 3, 2: 4}, {})), done, [])


def test_constraints_hold_over_the_whole_episode():
    start = observation(obj(1), obj(2, "black", 0.2), obj(3, "blue", -0.2))
    touched = observation(obj(1), obj(2, "black", 0.25), obj(3, "blue", -0.2))
    assert constraint_holds(NoTouch(2), start, _record(start))
    assert not constraint_holds(NoTouch(2), start, _record(touched, start))
    three_high = observation(obj(1, z=0.1, on=2), obj(2, z=0.06, on=3), obj(3))
    assert not constraint_holds(MaxHeight(2), start, _record(three_high, start))
    assert constraint_holds(MaxHeight(2), start, _record(observation(obj(1, on=2), obj(2))))
    clear = observation(obj(1, x=0.15), obj(2, x=-0.2))
    assert constraint_holds(CenterClear(), start, _record(clear))
    assert not constraint_holds(CenterClear(), start, _record(start))


def test_question_rules():
    assert side_of(-0.2) == "left" and side_of(0.0) == "center" and side_of(0.09) == "right"
    assert relation_holds([0, -0.1], [0, 0.1], "below")
    assert not relation_holds([0, -0.1], [0, 0.1], "above")
    scene = observation(obj(1), obj(2, x=0.1), obj(3, x=-0.1, on=2))
    assert feasible(scene, [("grasp", 1), ("place_on", 3)])
    assert not feasible(scene, [("grasp", 1), ("place_on", 3), ("grasp", 3)])
    assert not feasible(scene, [("grasp", 2)])  # something is on it
    assert not feasible(scene, [("grasp", 1), ("grasp", 3)])  # hand already full
