"""Relative placement on real physics: the point tasks.relations picks, placed at with the
sim's `place <obj> at [x, y]`, makes the RelativeGoal hold; no point off the table."""

from __future__ import annotations

import pytest

from bus.sim_messages import ResetRequest, Scene, SceneObject
from sim_host.env import TabletopEnv
from tasks import world_view as W
from tasks.goals import RelativeGoal
from tasks.relations import target_point

SUBJECT, ANCHOR, SECOND = 1, 2, 3


@pytest.fixture(scope="module")
def env():
    e = TabletopEnv("relations-test")
    try:
        yield e
    finally:
        e.close()


def _scene(env, anchor_xy, second_xy=(0.2, 0.1), subject_xy=(-0.1, -0.15)):
    blocks = [
        SceneObject(kind="block", color="red", shape="cube", position=list(subject_xy)),
        SceneObject(kind="block", color="blue", shape="cylinder", position=list(anchor_xy)),
        SceneObject(kind="block", color="green", shape="cube", position=list(second_xy)),
    ]
    return env.reset_request(ResetRequest(scene=Scene(objects=blocks)))


@pytest.mark.parametrize(
    ("kind", "start"),  # the subject starts where the relation does not hold
    [("left_of", (0.2, -0.1)), ("right_of", (-0.2, -0.1)), ("behind", (0.15, -0.15)),
     ("in_front_of", (0.15, 0.2)), ("next_to", (0.25, -0.2))],
)  # fmt: skip
def test_placing_at_the_target_point_makes_the_relation_hold(env, kind, start):
    obs = _scene(env, (0.0, 0.05), subject_xy=start)
    goal = RelativeGoal(SUBJECT, kind, ANCHOR)
    assert not goal.holds(obs)
    point = target_point(kind, W.by_id(obs, SUBJECT), W.by_id(obs, ANCHOR), obs)
    assert point is not None
    assert env.do(f"pick {W.entity(SUBJECT)}").ok
    result = env.do(f"place {W.entity(SUBJECT)} at [{point[0]:.3f}, {point[1]:.3f}]")
    assert result.ok, result.reason
    assert goal.check(result.observation).ok, goal.check(result.observation).reason


def test_between_two_blocks(env):
    obs = _scene(env, (-0.2, 0.1), second_xy=(0.2, 0.1))
    goal = RelativeGoal(SUBJECT, "between", ANCHOR, SECOND)
    assert goal.check(obs).reason == "<obj_1> is not between <obj_2> and <obj_3>"
    point = target_point("between", W.by_id(obs, SUBJECT), W.by_id(obs, ANCHOR), obs,
                         W.by_id(obs, SECOND))  # fmt: skip
    assert env.do(f"pick {W.entity(SUBJECT)}").ok
    result = env.do(f"place {W.entity(SUBJECT)} at [{point[0]:.3f}, {point[1]:.3f}]")
    assert result.ok and goal.holds(result.observation), result.reason


def test_no_point_off_the_table_or_where_something_stands(env):
    obs = _scene(env, (-0.3, 0.0))  # the anchor at the left edge: nothing fits left of it
    subject, anchor = W.by_id(obs, SUBJECT), W.by_id(obs, ANCHOR)
    assert target_point("left_of", subject, anchor, obs) is None
    assert target_point("on", subject, anchor, obs) is None
    edge = _scene(env, (0.0, 0.2))  # the anchor at the back edge: nothing fits behind it
    assert target_point("behind", W.by_id(edge, SUBJECT), W.by_id(edge, ANCHOR), edge) is None


def test_a_taken_spot_gives_way_to_one_further_out_or_to_the_side(env):
    """The green cube stands where "right of the blue one" would first aim: the point is
    found beyond it or beside it, free, and the relation holds there on the physics."""
    obs = _scene(env, (0.0, 0.05), second_xy=(0.09, 0.05), subject_xy=(-0.2, -0.15))
    subject, anchor, green = (W.by_id(obs, i) for i in (SUBJECT, ANCHOR, SECOND))
    point = target_point("right_of", subject, anchor, obs)
    assert point is not None
    straight_out = [anchor.position[0] + 0.09, anchor.position[1]]  # where green stands
    assert W.distance_xy(point, straight_out) > 0.03, point
    assert env.do(f"pick {W.entity(SUBJECT)}").ok
    result = env.do(f"place {W.entity(SUBJECT)} at [{point[0]:.3f}, {point[1]:.3f}]")
    assert result.ok, result.reason
    assert RelativeGoal(SUBJECT, "right_of", ANCHOR).holds(result.observation)
    moved = W.distance_xy(W.by_id(result.observation, SECOND).position, green.position)
    assert moved < 0.005, f"the green cube was pushed {moved:.3f} m"


@pytest.mark.parametrize("seed", range(6))
def test_the_l2_family_names_the_point_its_goal_holds_at_and_the_oracle_gets_there(env, seed):
    """l2, the point the assistant computes for a relative placement: the instruction writes
    the goal's point, the point is free beside another object, and the oracle reaches it on
    the physics (the family the model learns `place <obj> at [x, y]` from)."""
    from tasks.oracle import OraclePlanner
    from tasks.prompts import point_text
    from tasks.runner import LocalSimClient, run_episode, start_episode
    from tasks.suites import all_tasks

    task = all_tasks()["l2"]
    episode, obs = start_episode(task, LocalSimClient(env), 4, "train", seed)
    assert point_text(episode.goal.point) in episode.question, episode.question
    assert not episode.goal.holds(obs)
    result = run_episode(task, OraclePlanner(), LocalSimClient(env), 4, "train", seed)
    assert result.score, result


def test_a_point_is_written_in_centimetres_without_a_negative_zero():
    from tasks.prompts import point_text

    assert point_text([0.1234, -0.0012]) == "[0.12, 0.00]"
    assert point_text((-0.3, 0.2)) == "[-0.30, 0.20]"


@pytest.mark.parametrize("seed", range(4))
def test_the_oracle_rebuilds_a_tower_a_disturbance_knocked_down(env, seed):
    """p3 is judged as the whole tower, so after a disturbance moves one of its blocks the
    oracle rebuilds it from the bottom up (stacking only the top, 1 of these 4 held)."""
    from tasks.oracle import OraclePlanner
    from tasks.runner import LocalSimClient, run_episode
    from tasks.suites import all_tasks

    result = run_episode(
        all_tasks()["p3"], OraclePlanner(), LocalSimClient(env), 4, "disturb", seed
    )
    assert result.score, result
