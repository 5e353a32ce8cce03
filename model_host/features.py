"""The model's view of an observation: one fixed-width state vector per object (φ_state's
input). Object-centric and order-free: nothing depends on where an object sits in the list,
so a model trained on 3-5 objects can read 8.
"""

from __future__ import annotations

import math

import numpy as np

from bus.sim_messages import ObjectState, Observation

COLORS = ("red", "green", "blue", "yellow", "white", "black", "purple", "orange", "pink",
          "brown", "gray")  # fmt: skip
SHAPES = ("cube", "cylinder", "triangle", "bar")
KINDS = ("block", "object", "receptacle")
CATEGORIES = ("block", "fruit", "toy", "dishes", "stationery", "electronics", "cleaning",
              "bathroom", "receptacle")  # fmt: skip
SIZES = ("small", "large", "medium")
POSITION_SCALE = 0.4  # metres: table half width, so coordinates land in about [-1, 1]
HEIGHT_SCALE = 0.1
EXTENT_SCALE = 0.1
MAX_OBJECTS = 16


def _one_hot(value: str, vocabulary: tuple[str, ...]) -> list[float]:
    """A one-hot over ``vocabulary``, plus a final 'other' slot for anything unseen."""
    out = [0.0] * (len(vocabulary) + 1)
    out[vocabulary.index(value) if value in vocabulary else len(vocabulary)] = 1.0
    return out


def object_vector(obj: ObjectState, holding: int | None, covered: bool = False) -> list[float]:
    """One object's row. ``covered``: another object rests on this one. The last column, so
    a checkpoint trained before it reads the first ``state_dim`` columns as it always did
    (EmbodiedLMConfig.state_dim); without it a stack's lower block (a cover on it, to be
    cleared in p2) and its upper block (resting on another, to be built on in p3) differ
    only in other rows, and the model cleared both."""
    x, y, z = obj.position
    hx, hy, hz = obj.half_extents
    return [
        x / POSITION_SCALE, y / POSITION_SCALE, z / HEIGHT_SCALE,
        math.sin(obj.yaw), math.cos(obj.yaw), obj.tilt,
        hx / EXTENT_SCALE, hy / EXTENT_SCALE, hz / EXTENT_SCALE,
        float(obj.in_gripper), float(obj.resting_on is not None),
        float(holding is not None and holding != obj.id),  # the hand is busy with another
        *_one_hot(obj.color, COLORS), *_one_hot(obj.shape, SHAPES), *_one_hot(obj.kind, KINDS),
        *_one_hot(obj.category, CATEGORIES), *_one_hot(obj.size, SIZES),
        float(covered),
    ]  # fmt: skip


STATE_DIM = len(
    object_vector(
        ObjectState(id=1, entity="<obj_1>", name="", kind="block", color="red", shape="cube",
                    category="block", size="small", position=[0.0, 0.0, 0.0], yaw=0.0,
                    half_extents=[0.0, 0.0, 0.0], resting_on=None, in_gripper=False),
        None,
    )
)  # fmt: skip


def object_ids(obs: Observation) -> list[int]:
    """The scene's object ids in ascending order: row i of :func:`state_matrix` is ids[i].

    Ids need not be 1..n (training relabels them, model_host.augment), only distinct and
    within 1..MAX_OBJECTS, since each has an entity token ``<obj_id>``."""
    ids = sorted(o.id for o in obs.objects)
    if not 1 <= len(ids) <= MAX_OBJECTS:
        raise ValueError(f"a scene needs 1 to {MAX_OBJECTS} objects, got {len(ids)}")
    if len(set(ids)) != len(ids) or ids[0] < 1 or ids[-1] > MAX_OBJECTS:
        raise ValueError(f"object ids must be distinct and within 1..{MAX_OBJECTS}, got {ids}")
    return ids


def state_matrix(obs: Observation) -> np.ndarray:
    """(n_objects, STATE_DIM) float32, one row per object in ascending id order.

    ValueError names the problem for an empty scene, too many objects, bad ids or a
    non-finite value, so the model host can refuse the request clearly."""
    ids = object_ids(obs)
    holding = next((o.id for o in obs.objects if o.in_gripper), None)
    supports = {o.resting_on for o in obs.objects if o.resting_on is not None}
    rows = {o.id: object_vector(o, holding, o.id in supports) for o in obs.objects}
    matrix = np.array([rows[i] for i in ids], dtype=np.float32)
    if not np.isfinite(matrix).all():
        bad = ids[int(np.argwhere(~np.isfinite(matrix))[0][0])]
        raise ValueError(f"object <obj_{bad}> has a non-finite value in its state")
    return matrix
