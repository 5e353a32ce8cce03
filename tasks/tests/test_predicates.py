"""Every goal and constraint on hand-built true and false states, and the reasons they give."""

from __future__ import annotations

from bus.sim_messages import Scene
from tasks.base import Episode, StepRecord
from tasks.goals import (
    CenterClear,
    ClusterGoal,
    GraspGoal,
    MaxHeight,
    NoTouch,
    PlaceGoal,
    PushPairGoal,
    SortGoal,
    StackGoal,
    TidyGoal,
    judge,
)
from tasks.qa import feasible, relation_holds, side_of
from tasks.suites import all_tasks
from tasks.tests.factory import obj, observation

TASKS = all_tasks()


def _episode(task_id: str, goal: object, constraints=()) -> Episode:
    return Episode(
        task_id, 0, "test", Scene(objects=[]), "", goal, 10, constraints=list(constraints)
    )


def _record(*observations) -> list[StepRecord]:
    return [StepRecord("step", True, "", o) for o in observations]


def test_grasp_needs_the_target_in_the_gripper():
    task = TASKS["p1"]
    ep = _episode("p1", GraspGoal(2))
    start = observation(obj(1), obj(2, "green", 0.1))
    assert task.success(ep, start, _record(observation(obj(1), obj(2, "green", held=True))))
    assert not task.success(ep, start, _record(observation(obj(1, held=True), obj(2, "green"))))
    assert not task.success(ep, start, [])
    assert GraspGoal(2).check(start).reason == "<obj_2> is not in the gripper"


def test_stack_needs_rest_on_bottom_and_not_held():
    on = observation(obj(1, "white", z=0.06, on=2), obj(2, "red"))
    held = observation(obj(1, "white", z=0.06, on=2, held=True), obj(2, "red"))
    apart = observation(obj(1, "white", x=0.2), obj(2, "red"))
    goal = StackGoal(1, 2)
    assert goal.holds(on)
    assert not goal.holds(held)
    assert goal.check(held).reason == "<obj_1> is still in the gripper"
    assert goal.check(apart).reason == "<obj_1> is not on <obj_2>"


def test_place_tolerances_corner_and_center():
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
    goal = SortGoal(["red", "blue"])
    assert goal.holds(good)
    assert not goal.holds(split_colour)
    assert not goal.holds(shared_corner)
    assert TASKS["t2"].success(_episode("t2", SortGoal(["red", "blue"])), good, [])


def test_one_side_together_clusters_and_leaves_the_other_side():
    task = TASKS["t3"]
    start = observation(obj(1, x=-0.3), obj(2, x=-0.1, y=0.1), obj(3, x=0.2))
    goal = ClusterGoal("left", [1, 2], [3], others_at={3: [0.2, 0.0, 0.02]})
    ep = _episode("t3", goal)
    together = observation(obj(1, x=-0.2), obj(2, x=-0.16), obj(3, x=0.2))
    right_moved = observation(obj(1, x=-0.2), obj(2, x=-0.16), obj(3, x=0.26))
    assert goal.together(together)
    assert goal.together(right_moved) and not goal.holds(right_moved)
    assert task.success(ep, start, _record(together))
    assert not task.success(ep, start, _record(right_moved))
    assert not task.success(ep, start, [])


def test_tidy_needs_every_object_in_its_receptacle():
    bin_, tray = obj(3, "blue", 0.2, kind="receptacle"), obj(4, "gray", -0.2, kind="receptacle")
    done = observation(obj(1, on=3, kind="object"), obj(2, on=4, kind="object"), bin_, tray)
    wrong = observation(obj(1, on=4, kind="object"), obj(2, on=4, kind="object"), bin_, tray)
    pile = observation(obj(1, on=3, kind="object"), obj(2, on=1, kind="object"), bin_, tray)
    assert TidyGoal({1: 3, 2: 4}, {}).holds(done)
    assert not TidyGoal({1: 3, 2: 4}, {}).holds(wrong)
    assert TidyGoal({1: 3, 2: 3}, {}).holds(pile)
    assert TASKS["ty"].success(_episode("ty", TidyGoal({1: 3, 2: 4}, {})), done, [])


def test_constraints_hold_over_the_whole_episode():
    start = observation(obj(1), obj(2, "black", 0.2), obj(3, "blue", -0.2))
    touched = observation(obj(1), obj(2, "black", 0.25), obj(3, "blue", -0.2))
    assert NoTouch(2).check([start, start])
    assert not NoTouch(2).check([start, touched, start])
    three_high = observation(obj(1, z=0.1, on=2), obj(2, z=0.06, on=3), obj(3))
    assert not MaxHeight(2).check([start, three_high, start])
    assert MaxHeight(2).check([start, observation(obj(1, on=2), obj(2))])
    clear = observation(obj(1, x=0.15), obj(2, x=-0.2))
    assert CenterClear().check([start, clear])
    assert not CenterClear().check([start, start])


def test_judge_reports_the_first_thing_that_does_not_hold():
    start = observation(obj(1), obj(2, "black", 0.2), obj(3, "blue", -0.2, 0.1))
    stacked_touching = observation(obj(1, z=0.06, on=3), obj(2, "black", 0.25), obj(3, "blue"))
    verdict = judge(StackGoal(1, 3), [NoTouch(2)], [start, stacked_touching])
    assert not verdict and verdict.reason == "<obj_2> was touched"
    assert not judge(StackGoal(1, 3), [NoTouch(2)], [start]).ok


def test_question_rules():
    assert side_of(-0.2) == "left" and side_of(0.0) == "center" and side_of(0.09) == "right"
    assert relation_holds([0, -0.1], [0, 0.1], "below")
    assert not relation_holds([0, -0.1], [0, 0.1], "above")
    scene = observation(obj(1), obj(2, x=0.1), obj(3, x=-0.1, on=2))
    assert feasible(scene, [("grasp", 1), ("place_on", 3)])
    assert not feasible(scene, [("grasp", 1), ("place_on", 3), ("grasp", 3)])
    assert not feasible(scene, [("grasp", 2)])  # something is on it
    assert not feasible(scene, [("grasp", 1), ("grasp", 3)])  # hand already full
