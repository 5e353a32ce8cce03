"""Wire messages of the simulator host: scenes, skills, observations, disturbances."""

from __future__ import annotations

from typing import Literal

from bus.schema import Message

ObjectKind = Literal["block", "object", "receptacle"]


class ObjectState(Message):
    """One object as observed: identity, appearance and physical state."""

    SCHEMA = "tt.ObjectState"

    id: int
    entity: str  # "<obj_2>": the entity token the model and the prompts use
    name: str
    kind: ObjectKind
    color: str
    shape: str
    category: str
    size: str  # "small" | "large" for blocks; "medium" for household objects
    position: list[float]  # [x, y, z] in metres, table frame
    yaw: float  # radians about +z
    half_extents: list[float]  # [hx, hy, hz] of the bounding box, metres
    resting_on: int | None  # id of the object it rests on; None when on the table or held
    in_gripper: bool
    tilt: float = 0.0  # radians between the object's up axis and +z (0 upright; ~1.57 on its side)


class GripperState(Message):
    SCHEMA = "tt.GripperState"

    position: list[float]  # [x, y, z] of the grasp point
    opening: float  # finger gap in metres
    closed: bool
    holding: int | None  # id of the object held between the fingers, from contacts
    yaw: float = 0.0  # radians about +z of the finger (squeeze) axis


class Observation(Message):
    SCHEMA = "tt.Observation"
    VERSION = 1

    robot: str
    step: int  # skills executed since the last reset
    sim_time: float
    objects: list[ObjectState]
    gripper: GripperState
    regions: dict[str, list[float]]  # region name -> [x, y] centre point
    disturbances: int = 0  # outside disturbances applied since the last reset
    world: str = ""  # this table's id, new at every reset and every sim start


class SceneObject(Message):
    """One object of an explicit scene; fields left empty are sampled from the seed."""

    SCHEMA = "tt.SceneObject"

    kind: ObjectKind = "block"
    name: str = ""
    color: str = ""
    shape: str = ""
    size: str = ""
    position: list[float] | None = None  # [x, y]; z is found by the physics
    yaw: float = 0.0
    on: int | None = None  # index in the scene list of the object it starts on


class Scene(Message):
    SCHEMA = "tt.Scene"

    objects: list[SceneObject]


class ResetRequest(Message):
    """Either a seeded random scene of ``objects`` objects, or an explicit ``scene``."""

    SCHEMA = "tt.ResetRequest"

    seed: int = 0
    objects: int = 5
    scene: Scene | None = None
    household: int = 0  # how many of the ``objects`` are household objects instead of blocks
    receptacles: int = 0  # bins / trays added on top of ``objects``


class SkillRequest(Message):
    """A skill in text form, e.g. ``pick <obj_2>`` or ``place <obj_2> on <obj_4>``."""

    SCHEMA = "tt.SkillRequest"

    text: str
    world: str = ""  # set: run only on that table (refused once a reset or restart made another)


class SkillResult(Message):
    SCHEMA = "tt.SkillResult"

    skill: str
    ok: bool
    reason: str  # "" when ok; else e.g. "blocked: <obj_3> is on top", "slipped", "unreachable"
    observation: Observation


class StateRequest(Message):
    SCHEMA = "tt.StateRequest"


class FrameRequest(Message):
    """Ask for one camera frame of the current state (the ViT encoder's input)."""

    SCHEMA = "tt.FrameRequest"

    size: int = 64  # square, pixels
    camera: str = "top"


class Frame(Message):
    SCHEMA = "tt.Frame"

    step: int  # the observation step the frame shows
    width: int
    height: int
    png: bytes  # RGB


class CameraMeta(Message):
    """Sent as the attachment of a camera frame (the payload is the PNG itself)."""

    SCHEMA = "tt.CameraMeta"

    robot: str
    camera: str
    step: int
    sim_time: float
    width: int
    height: int
    kind: Literal["rgb", "segmentation"] = "rgb"  # segmentation: id per pixel, 0 none, 255 hand


class Disturbance(Message):
    """An outside push or move of an object, as in PaLM-E's adversarial demo."""

    SCHEMA = "tt.Disturbance"

    object: int  # object id
    kind: Literal["push", "move"] = "move"
    to: list[float] | None = None  # [x, y] target for a move
    impulse: list[float] | None = None  # [vx, vy] velocity change for a push, m/s
