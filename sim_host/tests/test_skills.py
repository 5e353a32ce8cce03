"""Skills judged by the physics: stacking holds, covered picks fail, receptacles, pushes."""

from __future__ import annotations

import numpy as np
import pytest

from bus.sim_messages import Disturbance, SceneObject
from sim_host.regions import region_point
from sim_host.tests.conftest import block, scene


def test_block_placed_on_another_still_rests_on_it_after_a_second(env) -> None:
    env.reset(scene=scene(block("red", 0.1, 0.0), block("green", -0.1, 0.05, size="large")))
    assert env.do("pick <obj_1>").ok
    result = env.do("place <obj_1> on <obj_2>")
    assert result.ok, result.reason
    env.hand.wait(1.0)
    obs = env.observe()
    assert obs.objects[0].resting_on == 2
    assert not obs.objects[0].in_gripper
    assert (
        np.linalg.norm(np.subtract(obs.objects[0].position[:2], obs.objects[1].position[:2])) < 0.01
    )


def test_picking_a_covered_block_fails_in_the_physics(env) -> None:
    env.reset(scene=scene(block("red", 0.0, 0.0), block("blue", 0.0, 0.0, on=0)))
    assert env.observe().objects[1].resting_on == 1
    result = env.do("pick <obj_1>")
    assert not result.ok
    assert result.reason == "blocked: <obj_2> is on top"
    obs = result.observation
    assert not obs.objects[0].in_gripper and obs.gripper.holding is None
    assert obs.objects[1].resting_on == 1  # the top block was not knocked off


def test_place_requires_holding(env) -> None:
    env.reset(scene=scene(block("red", 0.0, 0.0), block("blue", 0.15, 0.0)))
    result = env.do("place <obj_1> on <obj_2>")
    assert not result.ok and result.reason == "not holding <obj_1>"


def test_place_in_receptacle(env) -> None:
    env.reset(
        scene=scene(
            SceneObject(kind="receptacle", shape="bin", color="blue", position=[0.15, 0.05]),
            block("red", -0.15, -0.1),
            SceneObject(kind="object", name="apple", position=[-0.15, 0.12]),
        )
    )
    for obj in (2, 3):
        assert env.do(f"pick <obj_{obj}>").ok
        result = env.do(f"place <obj_{obj}> in <obj_1>")
        assert result.ok, result.reason
        assert result.observation.objects[obj - 1].resting_on == 1
    result = env.do("place <obj_2> in <obj_3>")
    assert not result.ok and result.reason.startswith("not holding")


def test_place_at_region(env) -> None:
    env.reset(scene=scene(block("red", 0.0, 0.0)))
    assert env.do("pick <obj_1>").ok
    result = env.do("place <obj_1> at top_left")
    assert result.ok, result.reason
    assert (
        np.linalg.norm(
            np.subtract(result.observation.objects[0].position[:2], region_point("top_left"))
        )
        < 0.03
    )


def test_push_moves_a_block_to_a_region(env) -> None:
    env.reset(scene=scene(block("yellow", 0.05, -0.05)))
    result = env.do("push <obj_1> to top right corner")
    assert result.ok, result.reason
    obj = result.observation.objects[0]
    assert np.linalg.norm(np.subtract(obj.position[:2], region_point("top_right"))) < 0.03
    assert obj.resting_on is None and abs(obj.tilt) < 0.1


def test_push_a_block_to_another(env) -> None:
    env.reset(
        scene=scene(block("yellow", 0.2, -0.1), block("yellow", -0.15, 0.1, shape="cylinder"))
    )
    result = env.do("push <obj_1> to <obj_2>")
    assert result.ok, result.reason
    a, b = result.observation.objects
    assert np.linalg.norm(np.subtract(a.position[:2], b.position[:2])) < 0.05


def test_same_seed_and_skills_give_the_same_state(env) -> None:
    skills = ["pick <obj_1>", "place <obj_1> on <obj_2>", "push <obj_3> to center", "pick <obj_4>"]

    def run() -> np.ndarray:
        env.reset(seed=7, n_objects=5)
        for text in skills:
            env.do(text)
        return env.sim.data.qpos.copy()

    first, second = run(), run()
    assert np.array_equal(first, second)


def test_disturbances(env) -> None:
    env.reset(scene=scene(block("red", 0.0, 0.0), block("blue", 0.2, 0.1)))
    obs = env.disturb(Disturbance(object=1, kind="move", to=[-0.2, -0.1]))
    assert np.allclose(obs.objects[0].position[:2], [-0.2, -0.1], atol=0.01)
    obs = env.disturb(Disturbance(object=2, kind="push", impulse=[0.3, 0.0]))
    assert obs.objects[1].position[0] > 0.2 + 0.005
    with pytest.raises(ValueError, match="off the table"):
        env.disturb(Disturbance(object=1, kind="move", to=[2.0, 0.0]))
    with pytest.raises(ValueError, match="unknown object 9"):
        env.disturb(Disturbance(object=9, kind="move", to=[0.0, 0.0]))
