"""Observations read off the physical state: poses, contacts, the hand."""

from __future__ import annotations

from bus.sim_messages import GripperState, ObjectState, Observation
from sim_host.parse import entity
from sim_host.regions import REGION_POINTS
from sim_host.sim import Sim

CLOSED_GAP = 0.002  # finger gap under which the gripper counts as closed on nothing

_REGIONS = {name: [float(x), float(y)] for name, (x, y) in REGION_POINTS.items()}


def _r(value: float) -> float:
    """Rounded for the wire; physics keeps full precision."""
    return round(float(value), 5)


def object_state(sim: Sim, obj: int, held: int | None) -> ObjectState:
    spec = sim.spec(obj)
    in_gripper = held == obj
    return ObjectState(
        id=obj,
        entity=entity(obj),
        name=spec.name,
        kind=spec.kind,  # type: ignore[arg-type]
        color=spec.color,
        shape=spec.shape,
        category=spec.category,
        size=spec.size,
        position=[_r(v) for v in sim.position(obj)],
        yaw=_r(sim.yaw(obj)),
        tilt=_r(sim.tilt(obj)),
        half_extents=[_r(v) for v in spec.half_extents],
        resting_on=None if in_gripper else sim.resting_on(obj),
        in_gripper=in_gripper,
    )


def gripper_state(sim: Sim, held: int | None) -> GripperState:
    hand = sim.hand()
    gap = sim.finger_gap()
    return GripperState(
        position=[_r(v) for v in hand[:3]],
        opening=_r(gap),
        yaw=_r(hand[3]),
        closed=held is not None or gap < CLOSED_GAP,
        holding=held,
    )


def observe(sim: Sim, robot: str, step: int, disturbances: int = 0, world: str = "") -> Observation:
    held = sim.held()
    return Observation(
        robot=robot,
        step=step,
        sim_time=_r(sim.data.time),
        objects=[object_state(sim, k, held) for k in sim.objects()],
        gripper=gripper_state(sim, held),
        regions=_REGIONS,
        disturbances=disturbances,
        world=world,
    )
