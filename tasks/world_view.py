"""Reading an Observation the way a planner or a goal check needs: lookups, stacks, distances.

Everything here works on the observed state only (bus.sim_messages.Observation), never on
simulator internals, so the oracle plans from exactly what a model would see.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from bus.sim_messages import ObjectState, Observation


def by_id(obs: Observation, obj_id: int) -> ObjectState:
    for obj in obs.objects:
        if obj.id == obj_id:
            return obj
    raise KeyError(f"no object {obj_id} in the observation")


def entity(obj_id: int) -> str:
    return f"<obj_{obj_id}>"


def distance_xy(a: Iterable[float], b: Iterable[float]) -> float:
    ax, ay = list(a)[:2]
    bx, by = list(b)[:2]
    return math.hypot(ax - bx, ay - by)


def blocks(obs: Observation) -> list[ObjectState]:
    return [o for o in obs.objects if o.kind == "block"]


def held(obs: Observation) -> int | None:
    for obj in obs.objects:
        if obj.in_gripper:
            return obj.id
    return None


def on_top_of(obs: Observation, obj_id: int) -> list[ObjectState]:
    """Objects resting directly on ``obj_id``."""
    return [o for o in obs.objects if o.resting_on == obj_id and not o.in_gripper]


def topmost_above(obs: Observation, obj_id: int) -> int | None:
    """The top of the stack standing on ``obj_id`` (None when nothing is on it)."""
    above = on_top_of(obs, obj_id)
    if not above:
        return None
    top = above[0].id
    while next_up := on_top_of(obs, top):
        top = next_up[0].id
    return top


def is_clear(obs: Observation, obj_id: int) -> bool:
    return not on_top_of(obs, obj_id)


def stack_height(obs: Observation, obj_id: int) -> int:
    """How many objects high the stack under and including ``obj_id`` is."""
    height, current, seen = 1, by_id(obs, obj_id), {obj_id}
    while current.resting_on is not None and current.resting_on not in seen:
        seen.add(current.resting_on)
        current = by_id(obs, current.resting_on)
        if current.kind == "receptacle":
            break
        height += 1
    return height


def max_stack_height(obs: Observation) -> int:
    movable = [o for o in obs.objects if o.kind != "receptacle" and not o.in_gripper]
    return max((stack_height(obs, o.id) for o in movable), default=0)


def in_receptacle(obs: Observation, obj_id: int, receptacle_id: int) -> bool:
    """Resting in the receptacle: on its floor, or on something that is (a small pile)."""
    current, seen = by_id(obs, obj_id), set()
    while current.resting_on is not None and current.id not in seen:
        seen.add(current.id)
        if current.resting_on == receptacle_id:
            return not by_id(obs, obj_id).in_gripper
        current = by_id(obs, current.resting_on)
    return False


def with_color(obs: Observation, color: str, kind: str = "block") -> list[ObjectState]:
    return [o for o in obs.objects if o.color == color and o.kind == kind]
