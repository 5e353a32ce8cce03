"""Hand-built observations for predicate tests: no physics, exact positions."""

from __future__ import annotations

from bus.sim_messages import GripperState, ObjectState, Observation

REGIONS = {
    "top_left": [-0.32, 0.22], "top_right": [0.32, 0.22], "bottom_left": [-0.32, -0.22],
    "bottom_right": [0.32, -0.22], "top": [0.0, 0.22], "bottom": [0.0, -0.22],
    "left": [-0.32, 0.0], "right": [0.32, 0.0], "center": [0.0, 0.0],
}  # fmt: skip


def obj(
    obj_id: int, color: str = "red", x: float = 0.0, y: float = 0.0, z: float = 0.02,
    kind: str = "block", on: int | None = None, held: bool = False, name: str = "",
) -> ObjectState:  # fmt: skip
    return ObjectState(
        id=obj_id, entity=f"<obj_{obj_id}>", name=name or f"small {color} cube", kind=kind,
        color=color, shape="cube", category=kind, size="small", position=[x, y, z], yaw=0.0,
        half_extents=[0.02, 0.02, 0.02], resting_on=on, in_gripper=held,
    )  # fmt: skip


def observation(*objects: ObjectState) -> Observation:
    held = next((o.id for o in objects if o.in_gripper), None)
    gripper = GripperState(position=[0, 0, 0.2], opening=0.0, closed=held is not None, holding=held)
    return Observation(
        robot="test", step=0, sim_time=0.0, objects=list(objects), gripper=gripper, regions=REGIONS
    )
