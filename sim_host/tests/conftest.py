"""Shared fixtures for the physics tests; offscreen rendering goes through EGL by default."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

from bus.sim_messages import Scene, SceneObject
from sim_host.env import TabletopEnv


@pytest.fixture
def env() -> TabletopEnv:
    environment = TabletopEnv()
    yield environment
    environment.close()


def block(
    color: str, x: float, y: float, shape: str = "cube", size: str = "small", **kw
) -> SceneObject:
    return SceneObject(kind="block", color=color, shape=shape, size=size, position=[x, y], **kw)


def scene(*objects: SceneObject) -> Scene:
    return Scene(objects=list(objects))
