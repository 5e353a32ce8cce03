"""What a planning episode must achieve, as predicates on observed physical state.

Every planning goal checks itself: ``check(obs)`` says whether it holds and, when it does not,
why, in words a person can read. The families score episodes with them, the oracle stops on
them, the episode loop confirms a planner's ``done`` with them and the assistant composes its
instructions around them, so each rule (and each threshold, in tasks/thresholds.py) is written
once. Constraints are predicates over a whole episode: every observation, not only the last.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

from bus.sim_messages import ObjectState, Observation
from tasks import thresholds as T
from tasks import world_view as W
from tasks.relations import relation_holds


@dataclass(frozen=True)
class Verdict:
    """Whether a goal or constraint holds, and why not when it does not."""

    ok: bool
    reason: str = ""

    def __bool__(self) -> bool:
        return self.ok


HOLDS = Verdict(True)
CORNERS = ("top_left", "top_right", "bottom_left", "bottom_right")


def _e(obj: int) -> str:
    return W.entity(obj)


class Goal:
    """A planning goal. ``family`` names the task family whose wording plans it."""

    family: ClassVar[str]

    def check(self, obs: Observation) -> Verdict:
        raise NotImplementedError

    def holds(self, obs: Observation) -> bool:
        return self.check(obs).ok


class Constraint:
    """A clause that must hold over an episode's observations, first to last."""

    def check(self, observations: Sequence[Observation]) -> Verdict:
        raise NotImplementedError


def judge(
    goal: Goal, constraints: Sequence[Constraint], observations: Sequence[Observation]
) -> Verdict:
    """The goal on the last observation, then every constraint throughout."""
    verdict = goal.check(observations[-1])
    if not verdict:
        return verdict
    for constraint in constraints:
        if not (held := constraint.check(observations)):
            return held
    return HOLDS


# --- p1, p2, l1 --------------------------------------------------------------------------------
@dataclass
class GraspGoal(Goal):
    family: ClassVar[str] = "p1"
    target: int

    def check(self, obs: Observation) -> Verdict:
        held = W.held(obs)
        if held == self.target:
            return HOLDS
        if held is None:
            return Verdict(False, f"{_e(self.target)} is not in the gripper")
        return Verdict(False, f"the gripper holds {_e(held)}, not {_e(self.target)}")


@dataclass
class StackGoal(Goal):
    family: ClassVar[str] = "p2"
    top: int
    bottom: int

    def check(self, obs: Observation) -> Verdict:
        t = W.by_id(obs, self.top)
        if t.in_gripper:
            return Verdict(False, f"{_e(self.top)} is still in the gripper")
        if t.resting_on != self.bottom:
            return Verdict(False, f"{_e(self.top)} is not on {_e(self.bottom)}")
        return HOLDS


@dataclass
class TowerGoal(Goal):
    """``ids`` stand one on the next, bottom first: a stack put on a stack holds only while
    what was below it still stands (the top block landing on a toppled tower is no tower)."""

    family: ClassVar[str] = "p2"
    ids: tuple[int, ...]

    def __post_init__(self) -> None:
        if len(self.ids) < 2:
            raise ValueError(f"a tower needs two or more objects, got {self.ids}")

    @property
    def top(self) -> int:
        return self.ids[-1]

    @property
    def bottom(self) -> int:
        return self.ids[-2]

    def check(self, obs: Observation) -> Verdict:
        for below, above in zip(self.ids, self.ids[1:], strict=False):
            if not (verdict := StackGoal(above, below).check(obs)).ok:
                return verdict
        return HOLDS


@dataclass
class PlaceGoal(Goal):
    family: ClassVar[str] = "l1"
    target: int
    region: str

    def check(self, obs: Observation) -> Verdict:
        tolerance = T.CENTER_PLACE_TOLERANCE if self.region == "center" else T.PLACE_TOLERANCE
        obj = W.by_id(obs, self.target)
        if obj.in_gripper:
            return Verdict(False, f"{_e(self.target)} is still in the gripper")
        off = W.distance_xy(obj.position, obs.regions[self.region])
        if off > tolerance:
            return Verdict(False, f"{_e(self.target)} is {off:.2f} m from {self.region}")
        return HOLDS


@dataclass
class PointGoal(Goal):
    """``target`` stands at a table point (l2): where a relative placement or an undo puts it."""

    family: ClassVar[str] = "l2"
    target: int
    point: tuple[float, float]

    def check(self, obs: Observation) -> Verdict:
        obj = W.by_id(obs, self.target)
        if obj.in_gripper:
            return Verdict(False, f"{_e(self.target)} is still in the gripper")
        off = W.distance_xy(obj.position, self.point)
        if off > T.POINT_TOLERANCE:
            return Verdict(False, f"{_e(self.target)} is {off:.2f} m from {list(self.point)}")
        return HOLDS


RELATION_WORDS = {"left_of": "left of", "right_of": "right of", "behind": "behind",
                  "in_front_of": "in front of", "next_to": "next to", "between": "between",
                  "on": "on", "under": "under"}  # fmt: skip


@dataclass
class RelativeGoal(Goal):
    """``target`` stands in ``relation`` to ``anchor`` (and ``second``, for between): placed
    by `place <obj_j> at [x, y]` at tasks.relations.target_point, which the l2 family trains."""

    family: ClassVar[str] = "relative"
    target: int
    relation: str
    anchor: int
    second: int | None = None

    def check(self, obs: Observation) -> Verdict:
        o = W.by_id(obs, self.target)
        if o.in_gripper:
            return Verdict(False, f"{_e(self.target)} is still in the gripper")
        second = W.by_id(obs, self.second) if self.second is not None else None
        if relation_holds(self.relation, o, W.by_id(obs, self.anchor), second):
            return HOLDS
        others = _e(self.anchor) + (f" and {_e(self.second)}" if self.second else "")
        words = RELATION_WORDS.get(self.relation, self.relation)
        return Verdict(False, f"{_e(self.target)} is not {words} {others}")


# --- t1, t2, t3 --------------------------------------------------------------------------------
@dataclass
class PushPairGoal(Goal):
    family: ClassVar[str] = "t1"
    corner: str
    mover: int = 0  # set by the family's bind(): the block closest to the corner
    partner: int = 0

    def check(self, obs: Observation) -> Verdict:
        a, b = W.by_id(obs, self.mover), W.by_id(obs, self.partner)
        if a.in_gripper:
            return Verdict(False, f"{_e(self.mover)} is still in the gripper")
        if W.distance_xy(a.position, b.position) >= T.BLOCK_TO_BLOCK:
            return Verdict(False, f"{_e(self.mover)} is not next to {_e(self.partner)}")
        return HOLDS


def in_corner(obs: Observation, o: ObjectState, corner: str) -> bool:
    """A block counts as sorted into ``corner`` (t2's rule)."""
    return not o.in_gripper and W.distance_xy(o.position, obs.regions[corner]) <= T.SORT_TOLERANCE


def squatting(obs: Observation, o: ObjectState, corners: dict[str, str]) -> bool:
    """``o`` sits in the way of another colour's corner (``corners``: colour → corner)."""
    return any(
        W.distance_xy(o.position, obs.regions[c]) < T.SQUAT_RADIUS
        for color, c in corners.items()
        if color != o.color
    )


@dataclass
class SortGoal(Goal):
    family: ClassVar[str] = "t2"
    colors: list[str]
    corners: dict[str, str] = field(default_factory=dict)  # the plan's target, set by bind()

    def check(self, obs: Observation) -> Verdict:
        """Some one-colour-per-corner assignment has every block in its corner."""
        for corners in itertools.permutations(CORNERS, len(self.colors)):
            if all(
                in_corner(obs, o, corner)
                for color, corner in zip(self.colors, corners, strict=True)
                for o in W.with_color(obs, color)
            ):
                return HOLDS
        return Verdict(False, "the blocks are not sorted by colour into corners")


@dataclass
class ClusterGoal(Goal):
    family: ClassVar[str] = "t3"
    side: str
    members: list[int]  # set by bind() from the first observation
    others: list[int]
    others_at: dict[int, list[float]] = field(default_factory=dict)  # where the others began

    def together(self, obs: Observation) -> bool:
        """The members are one group, none held (the others aside)."""
        positions = [W.by_id(obs, m).position for m in self.members]
        return all(
            W.distance_xy(a, b) <= T.CLUSTER_DIAMETER
            for a, b in itertools.combinations(positions, 2)
        ) and not any(W.by_id(obs, m).in_gripper for m in self.members)

    def check(self, obs: Observation) -> Verdict:
        moved = [
            o
            for o in self.others
            if W.distance_xy(W.by_id(obs, o).position, self.others_at[o]) >= T.UNMOVED
        ]
        if moved:
            return Verdict(False, f"{', '.join(map(_e, moved))} moved from the {self.side} side")
        if not self.together(obs):
            return Verdict(False, f"the blocks on the {self.side} side are not together")
        return HOLDS


# --- ty ------------------------------------------------------------------------------------------
@dataclass
class TidyGoal(Goal):
    family: ClassVar[str] = "ty"
    placement: dict[int, int]  # object id -> receptacle id
    rules: dict[str, int]  # category -> receptacle id

    def check(self, obs: Observation) -> Verdict:
        missing = [o for o, r in self.placement.items() if not W.in_receptacle(obs, o, r)]
        if missing:
            return Verdict(False, f"{', '.join(map(_e, missing))} not in their receptacles yet")
        return HOLDS


# --- constraints (c1, c2, c3) ------------------------------------------------------------------
@dataclass
class NoTouch(Constraint):
    obj: int

    def check(self, observations: Sequence[Observation]) -> Verdict:
        start = W.by_id(observations[0], self.obj).position
        for o in observations:
            state = W.by_id(o, self.obj)
            if state.in_gripper or W.distance_xy(state.position, start) > T.UNTOUCHED:
                return Verdict(False, f"{_e(self.obj)} was touched")
        return HOLDS


@dataclass
class MaxHeight(Constraint):
    height: int = T.MAX_STACK_HEIGHT

    def check(self, observations: Sequence[Observation]) -> Verdict:
        if all(W.max_stack_height(o) <= self.height for o in observations):
            return HOLDS
        return Verdict(False, f"a stack grew higher than {self.height}")


@dataclass
class CenterClear(Constraint):
    radius: float = T.CENTER_CLEAR_RADIUS

    def holds_now(self, obs: Observation) -> bool:
        return all(
            W.distance_xy(o.position, obs.regions["center"]) > self.radius for o in obs.objects
        )

    def check(self, observations: Sequence[Observation]) -> Verdict:
        if self.holds_now(observations[-1]):
            return HOLDS
        return Verdict(False, "something is in the centre of the table")
