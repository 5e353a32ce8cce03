"""Grasping is friction between fingers and object: it lifts, and it drops when let go."""

from __future__ import annotations

import numpy as np

from sim_host.tests.conftest import block, scene


def test_lifted_block_rises_with_gripper_and_falls_when_released(env) -> None:
    env.reset(scene=scene(block("red", 0.05, 0.0), block("blue", -0.15, 0.1)))
    start = env.observe().objects[0].position
    result = env.do("pick <obj_1>")
    assert result.ok, result.reason
    held = result.observation.objects[0]
    assert held.in_gripper and result.observation.gripper.holding == 1
    assert held.position[2] > start[2] + 0.04
    # the block follows the hand through a move: no weld, only finger friction
    hand = env.hand
    hand.move([-0.1, -0.1, hand.target[2] + 0.02])
    obs = env.observe()
    assert np.allclose(obs.objects[0].position[:2], obs.gripper.position[:2], atol=0.01)
    assert env.sim.model.neq == 0
    # opening the fingers lets it fall to the table
    hand.open(0.1)
    hand.wait(0.6)
    obs = env.observe()
    assert not obs.objects[0].in_gripper
    assert abs(obs.objects[0].position[2] - start[2]) < 0.003


def test_every_block_shape_and_size_can_be_picked(env) -> None:
    for shape in ("cube", "cylinder", "triangle", "bar"):
        for size in ("small", "large"):
            for yaw in (0.0, 0.7, 2.2):
                env.reset(scene=scene(block("green", 0.1, -0.05, shape=shape, size=size, yaw=yaw)))
                result = env.do("pick <obj_1>")
                assert result.ok, (shape, size, yaw, result.reason)


def test_household_objects_can_be_picked(env) -> None:
    from bus.sim_messages import SceneObject

    for name in ("apple", "banana", "cup", "pencil", "toy car", "plate", "rubber duck"):
        env.reset(scene=scene(SceneObject(kind="object", name=name, position=[0.0, 0.05])))
        result = env.do("pick <obj_1>")
        assert result.ok, (name, result.reason)
