"""Where objects are relative to each other, on observed state: the predicates behind "the
block left of the cube" and "put it next to the bowl", and the table point that would make
one hold.

The person sits at the table's -y edge (the bottom of the map), so "in front of" is towards
them (-y) and "behind" away (+y); left and right are theirs (-x, +x). The predicates serve
grounding ("which block is left of the cube?") and the goal of a relative placement
(tasks.goals.RelativeGoal); ``target_point`` is the [x, y] a `place <obj_j> at [x, y]` step
aims at.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from bus.request_messages import RELATIONS
from bus.sim_messages import ObjectState, Observation
from sim_host.regions import on_table
from tasks import thresholds as T
from tasks import world_view as W

DIRECTIONS: dict[str, tuple[float, float]] = {  # unit step away from the anchor, per relation
    "left_of": (-1.0, 0.0),
    "right_of": (1.0, 0.0),
    "behind": (0.0, 1.0),
    "in_front_of": (0.0, -1.0),
}
FLOAT_SLACK = 1e-9  # metres: rounding in a distance computed back from a point
NEXT_TO_ORDER = ("right_of", "left_of", "in_front_of", "behind")  # tried in turn for next_to
FURTHER_OUT = (1.0, 1.5, 2.0, 2.5)  # "left of" etc.: multiples of the touching distance, tried
SIDEWAYS = (0.0, 0.5, -0.5)  # at each, shifted across the axis by these multiples of it
DIAGONAL = math.sqrt(0.5)  # a unit step at 45 degrees


def relation_holds(
    kind: str, o: ObjectState, anchor: ObjectState, second: ObjectState | None = None
) -> bool:
    """``o`` stands in relation ``kind`` to ``anchor`` (and ``second``, for between)."""
    (x, y, _), (ax, ay, _) = o.position, anchor.position
    if kind == "left_of":
        return x < ax - T.RELATION_MARGIN_XY
    if kind == "right_of":
        return x > ax + T.RELATION_MARGIN_XY
    if kind == "behind":
        return y > ay + T.RELATION_MARGIN_XY
    if kind == "in_front_of":
        return y < ay - T.RELATION_MARGIN_XY
    if kind == "next_to":
        gap = W.distance_xy(o.position, anchor.position) - _radius(o) - _radius(anchor)
        return gap <= T.NEXT_TO_GAP
    if kind == "on":
        return o.resting_on == anchor.id
    if kind == "under":
        return anchor.resting_on == o.id
    if kind == "between":
        if second is None:
            raise ValueError("relation 'between' needs a second anchor")
        return between(o.position, anchor.position, second.position)
    raise ValueError(f"unknown relation {kind!r}: one of {', '.join(RELATIONS)}")


def between(p: Sequence[float], a: Sequence[float], b: Sequence[float]) -> bool:
    """``p`` projects inside the segment a-b and lies within BETWEEN_SLACK of its line."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    length2 = dx * dx + dy * dy
    if length2 == 0:
        return False
    t = ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / length2
    if not 0.0 < t < 1.0:
        return False
    return W.distance_xy(p, (a[0] + t * dx, a[1] + t * dy)) <= T.BETWEEN_SLACK


def _radius(o: ObjectState) -> float:
    return math.hypot(o.half_extents[0], o.half_extents[1])


def _free(point: Sequence[float], subject: ObjectState, obs: Observation) -> bool:
    """Nothing but ``subject`` stands where it would go, and it stays on the table."""
    r = _radius(subject)
    if not on_table(point, r):
        return False
    return all(  # the anchor itself stands exactly that far: equal in reals, not in floats
        W.distance_xy(point, o.position) >= r + _radius(o) + T.RELATIVE_GAP - FLOAT_SLACK
        for o in obs.objects
        if o.id != subject.id and not o.in_gripper and o.resting_on is None
    )


def partway_point(
    subject: ObjectState, toward: Sequence[float], obs: Observation, keep_off: float = 0.0
) -> list[float] | None:
    """Where ``subject`` stands after moving "a bit" towards the table point ``toward``:
    LITTLE_MOVE along the line, or the whole way when that is nearer (less ``keep_off``, the
    room an object it moves towards keeps), shortened where another object stands in the
    way; None when no such point is free or it is already there."""
    x, y = subject.position[0], subject.position[1]
    dx, dy = toward[0] - x, toward[1] - y
    dist = math.hypot(dx, dy)
    room = dist - keep_off
    if room < T.POINT_TOLERANCE:
        return None
    for share in T.PARTWAY_SHRINK:
        step = min(T.LITTLE_MOVE, room) * share
        point = [x + dx / dist * step, y + dy / dist * step]
        if step >= T.POINT_TOLERANCE and _free(point, subject, obs):
            return point
    return None


def touching(anchor: ObjectState, subject: ObjectState) -> float:
    """Centre to centre, the two bounding circles RELATIVE_GAP apart."""
    return _radius(anchor) + _radius(subject) + T.RELATIVE_GAP


def target_point(
    kind: str,
    subject: ObjectState,
    anchor: ObjectState,
    obs: Observation,
    second: ObjectState | None = None,
) -> list[float] | None:
    """An [x, y] on the table where ``subject`` would stand in relation ``kind`` to the
    anchor(s) with room around it, or None when there is none (off the table, or taken).
    ``on``/``under`` are not points on the table: None."""
    if kind == "between":
        if second is None:
            raise ValueError("relation 'between' needs a second anchor")
        mid = [(anchor.position[0] + second.position[0]) / 2,
               (anchor.position[1] + second.position[1]) / 2]  # fmt: skip
        return mid if _free(mid, subject, obs) else None
    if kind == "next_to":
        candidates = _around(anchor, subject)
    elif kind in DIRECTIONS:
        candidates = _beyond(kind, anchor, subject)
    else:
        return None
    return next((p for p in candidates if _free(p, subject, obs)), None)


def _beyond(kind: str, anchor: ObjectState, subject: ObjectState) -> list[list[float]]:
    """Points on ``kind``'s side of the anchor, nearest first: straight out, then a little
    to either side, then further out (the relation holds at every one)."""
    (dx, dy), step = DIRECTIONS[kind], touching(anchor, subject)
    ax, ay = anchor.position[0], anchor.position[1]
    return [
        [ax + dx * out * step - dy * side * step, ay + dy * out * step + dx * side * step]
        for out in FURTHER_OUT
        for side in SIDEWAYS
    ]


def _around(anchor: ObjectState, subject: ObjectState) -> list[list[float]]:
    """Points touching the anchor: its four sides in NEXT_TO_ORDER, then the diagonals."""
    step = touching(anchor, subject)
    ax, ay = anchor.position[0], anchor.position[1]
    sides = [DIRECTIONS[k] for k in NEXT_TO_ORDER]
    diagonals = [(sx * DIAGONAL, sy * DIAGONAL) for sx in (1, -1) for sy in (-1, 1)]
    return [[ax + dx * step, ay + dy * step] for dx, dy in [*sides, *diagonals]]
