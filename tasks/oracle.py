"""The oracle planner: plans from the observed state only, one step at a time, so it re-plans
naturally after a failed step or a disturbance. It is the yardstick the model is held to and
the teacher its training data comes from.
"""

from __future__ import annotations

import math
import re

from bus.sim_messages import Observation
from tasks import world_view as W
from tasks.base import Episode, StepRecord, Task
from tasks.goals import (
    CenterClear,
    ClusterGoal,
    GraspGoal,
    MaxHeight,
    NoTouch,
    PlaceGoal,
    PointGoal,
    PushPairGoal,
    SortGoal,
    StackGoal,
    TidyGoal,
    TowerGoal,
    squatting,
)
from tasks.langtable import best_assignment
from tasks.prompts import DONE, point_text
from tasks.thresholds import SORT_SETTLED

BLOCKED_RE = re.compile(r"blocked: <obj_(\d+)>")
REGION_CLEAR = 0.11  # objects this close to a target point are moved away if it is full
REGION_PRECLEAR = 0.05  # ... and this close, before even trying
ON_POINT = 0.012  # a block this close to its corner point leaves room for a second one
RECENT_STEPS = 4
CLUSTER_TOUCH = 0.07  # a member this close to the anchor is already with the group
EDGE_SPOTS = ("center", "top", "bottom", "left", "right")
PARKING = ("top_left", "top_right", "bottom_left", "bottom_right", "top", "bottom", "left", "right")


class OraclePlanner:
    name = "oracle"

    def answer(self, task: Task, episode: Episode, obs: Observation) -> str:
        """Questions are answered from the observation by the task's own rules."""
        return task.expected(episode, obs, None)

    def verify(self, step: str, obs: Observation) -> None:
        """No failure detection of its own: the physics' result is the oracle's truth."""
        return None

    def next_step(
        self, task: Task, episode: Episode, obs: Observation, history: list[StepRecord]
    ) -> str:
        goal = episode.goal
        if isinstance(goal, GraspGoal):
            return _grasp(obs, goal)
        if isinstance(goal, TowerGoal):
            return _tower(obs, goal, episode.constraints, history)
        if isinstance(goal, StackGoal):
            return _stack(obs, goal, episode.constraints, history)
        if isinstance(goal, PointGoal):
            return _to_point(obs, goal, history)
        if isinstance(goal, PlaceGoal):
            return _place(obs, goal, history)
        if isinstance(goal, PushPairGoal):
            return _push_pair(goal, obs, history)
        if isinstance(goal, SortGoal):
            return _sort(obs, goal, history)
        if isinstance(goal, ClusterGoal):
            return _cluster(obs, goal)
        if isinstance(goal, TidyGoal):
            return _tidy(obs, goal)
        raise TypeError(f"the oracle cannot plan for {type(goal).__name__}")


def _e(obj: int) -> str:
    return W.entity(obj)


def _clear_or_pick(obs: Observation, target: int) -> str:
    """Pick the top of whatever stands on ``target``, else ``target`` itself."""
    top = W.topmost_above(obs, target)
    return f"pick {_e(top if top is not None else target)}"


def _grasp(obs: Observation, goal: GraspGoal) -> str:
    held = W.held(obs)
    if goal.holds(obs):
        return DONE
    if held is not None:
        return f"place {_e(held)} on the table"
    return _clear_or_pick(obs, goal.target)


def _parking_spot(
    obs: Observation, obj: int, avoid: list[list[float]], spots: tuple[str, ...] = PARKING
) -> str:
    """A named spot far from every other object and from the points to avoid."""

    def clearance(region: str) -> float:
        point = obs.regions[region]
        near = [o.position for o in obs.objects if o.id != obj] + avoid
        return min((W.distance_xy(point, p) for p in near), default=math.inf)

    return max(spots, key=clearance)


def _set_down(obs: Observation, obj: int, constraints: list[object], roomy: bool = False) -> str:
    """Put ``obj`` down out of the way; ``roomy`` when something will be stacked on it later."""
    avoid = [W.by_id(obs, c.obj).position for c in constraints if isinstance(c, NoTouch)]
    if any(isinstance(c, CenterClear) for c in constraints):
        avoid.append(obs.regions["center"])
    if avoid or roomy:
        return f"place {_e(obj)} at {_parking_spot(obs, obj, avoid)}"
    return f"place {_e(obj)} on the table"


def _in_center(obs: Observation, obj: int, c: CenterClear) -> bool:
    return W.distance_xy(W.by_id(obs, obj).position, obs.regions["center"]) <= c.radius


def _tower(
    obs: Observation, goal: TowerGoal, constraints: list[object], history: list[StepRecord]
) -> str:
    """A tower from the bottom up: the lowest level that does not stand is stacked first
    (a disturbance that knocked the bottom block off the one under it is rebuilt)."""
    for below, above in zip(goal.ids, goal.ids[1:], strict=False):
        if not StackGoal(above, below).holds(obs):
            return _stack(obs, StackGoal(above, below), constraints, history)
    return _stack(obs, StackGoal(goal.top, goal.bottom), constraints, history)


def _stack(
    obs: Observation, goal: StackGoal, constraints: list[object], history: list[StepRecord]
) -> str:
    """``goal.top`` onto ``goal.bottom``, clearing what stands on either first."""
    top, bottom = goal.top, goal.bottom
    held = W.held(obs)
    limit = next((c.height for c in constraints if isinstance(c, MaxHeight)), None)
    center = next((c for c in constraints if isinstance(c, CenterClear)), None)
    central = center is not None and _in_center(obs, bottom, center)
    if goal.holds(obs) and held is None and not central:
        return DONE
    bottom_too_high = limit is not None and W.stack_height(obs, bottom) + 1 > limit
    bottom_central = central
    blocker = _blocker(history)
    if held is not None:
        ready = W.is_clear(obs, bottom) and not bottom_too_high and not bottom_central
        if held == top and ready and blocker is None:
            return f"place {_e(top)} on {_e(bottom)}"
        return _set_down(obs, held, constraints, roomy=held == bottom)
    if blocker is not None and blocker not in (top, bottom) and W.is_clear(obs, blocker):
        return f"pick {_e(blocker)}"  # it crowds the bottom block: move it away first
    if center is not None:  # anything else in the centre moves out first
        for o in obs.objects:
            if (
                o.id not in (top, bottom)
                and _in_center(obs, o.id, center)
                and W.is_clear(obs, o.id)
            ):
                return f"pick {_e(o.id)}"
    for obj in (top, bottom):
        above = W.topmost_above(obs, obj)
        if above is not None and above != top:
            return f"pick {_e(above)}"
    if goal.holds(obs):  # on it, but the bottom must move: lift the top off first
        return f"pick {_e(top)}"
    if bottom_too_high or bottom_central:
        return f"pick {_e(bottom)}"
    return f"pick {_e(top)}"


def _place(obs: Observation, goal: PlaceGoal, history: list[StepRecord]) -> str:
    return _put_at(obs, goal, goal.target, obs.regions[goal.region], goal.region, history)


def _to_point(obs: Observation, goal: PointGoal, history: list[StepRecord]) -> str:
    return _put_at(obs, goal, goal.target, goal.point, point_text(goal.point), history)


def _put_at(
    obs: Observation, goal: PlaceGoal | PointGoal, target: int, point, where: str,
    history: list[StepRecord],
) -> str:  # fmt: skip
    """Put ``target`` at ``point`` (a region named ``where``, or a written [x, y]): what stands
    on it or crowds the spot is moved away first."""
    held = W.held(obs)
    if goal.holds(obs) and held is None:
        return DONE
    crowd = sorted(
        (o for o in obs.objects
         if o.id != target and not o.in_gripper and W.is_clear(obs, o.id)
         and W.distance_xy(o.position, point) < REGION_CLEAR),
        key=lambda o: W.distance_xy(o.position, point),
    )  # fmt: skip
    if held == target:
        last = history[-1] if history else None
        if crowd and last is not None and not last.ok and last.step.startswith("place"):
            return f"place {_e(held)} at {_parking_spot(obs, held, [point])}"  # clear it first
        return f"place {_e(target)} at {where}"
    if held is not None:
        return f"place {_e(held)} at {_parking_spot(obs, held, [point])}"
    crowding = [o for o in crowd if W.distance_xy(o.position, point) < REGION_PRECLEAR]
    if crowding or (crowd and _place_failed_before(history, target)):
        return f"pick {_e((crowding or crowd)[0].id)}"
    return _clear_or_pick(obs, target)


def _recently_full(history: list[StepRecord], regions) -> list[str]:
    """Regions a place was refused at ("no room") in the last few steps."""
    recent = history[-RECENT_STEPS:]
    return [
        r for r in regions
        if any(not h.ok and h.step.endswith(f" at {r}") and "no room" in h.reason for h in recent)
    ]  # fmt: skip


def _place_failed_before(history: list[StepRecord], obj: int) -> bool:
    return any(not r.ok and r.step.startswith(f"place {_e(obj)} at") for r in history)


def _push_pair(g: PushPairGoal, obs: Observation, history: list[StepRecord]) -> str:
    held = W.held(obs)
    if held is not None:  # an obstacle taken out of the way: park it clear of both blocks
        avoid = [W.by_id(obs, g.mover).position, W.by_id(obs, g.partner).position]
        return f"place {_e(held)} at {_parking_spot(obs, held, avoid)}"
    if g.holds(obs):
        return DONE
    blocker = _blocker(history)
    if blocker is not None and blocker not in (g.mover, g.partner) and W.is_clear(obs, blocker):
        return f"pick {_e(blocker)}"
    return f"push {_e(g.mover)} to {_e(g.partner)}"


def _blocker(history: list[StepRecord]) -> int | None:
    """The object a just-failed step said was in the way."""
    if not history or history[-1].ok:
        return None
    match = BLOCKED_RE.search(history[-1].reason)
    return int(match.group(1)) if match else None


def _sort(obs: Observation, goal: SortGoal, history: list[StepRecord]) -> str:
    """Corner by corner; the sim finds free room nearest the corner point. Blocks squatting
    in another colour's corner move first, so every corner has room for its own."""
    assignment = goal.corners or best_assignment(obs, goal.colors)
    held = W.held(obs)
    if held is not None:
        corner = assignment[W.by_id(obs, held).color]
        last = history[-1] if history else None
        if last is not None and not last.ok and last.step.startswith(f"place {_e(held)}"):
            return f"place {_e(held)} at {_parking_spot(obs, held, [], EDGE_SPOTS)}"
        return f"place {_e(held)} at {corner}"

    def distance(o) -> float:
        return W.distance_xy(o.position, obs.regions[assignment[o.color]])

    pending = [o for o in W.blocks(obs) if distance(o) > SORT_SETTLED]
    if not pending:
        return DONE
    for corner in _recently_full(history, assignment.values()):
        point = obs.regions[corner]
        blockers = [  # whatever crowds the corner, except a block of its colour on the point
            o for o in W.blocks(obs)
            if W.distance_xy(o.position, point) < REGION_CLEAR
            and not (assignment[o.color] == corner and W.distance_xy(o.position, point) < ON_POINT)
        ]  # fmt: skip
        if blockers:
            return f"pick {_e(min(blockers, key=lambda o: W.distance_xy(o.position, point)).id)}"

    def urgency(o) -> tuple[bool, float]:
        return squatting(obs, o, assignment), distance(o)

    return f"pick {_e(max(pending, key=urgency).id)}"


def _cluster(obs: Observation, goal: ClusterGoal) -> str:
    if goal.together(obs):
        return DONE
    points = [W.by_id(obs, m).position for m in goal.members]
    cx = sum(p[0] for p in points) / len(points)
    cy = sum(p[1] for p in points) / len(points)
    anchor = min(goal.members, key=lambda m: W.distance_xy(W.by_id(obs, m).position, (cx, cy)))
    anchor_pos = W.by_id(obs, anchor).position
    far = [m for m in goal.members if m != anchor]
    far.sort(key=lambda m: -W.distance_xy(W.by_id(obs, m).position, anchor_pos))
    for m in far:
        if W.distance_xy(W.by_id(obs, m).position, anchor_pos) > CLUSTER_TOUCH:
            return f"push {_e(m)} to {_e(anchor)}"
    return f"push {_e(far[0])} to {_e(anchor)}"


def _tidy(obs: Observation, goal: TidyGoal) -> str:
    held = W.held(obs)
    if held is not None:
        if held in goal.placement:
            return f"place {_e(held)} in {_e(goal.placement[held])}"
        return f"place {_e(held)} on the table"
    for obj, receptacle in sorted(goal.placement.items()):
        if not W.in_receptacle(obs, obj, receptacle):
            return _clear_or_pick(obs, obj)
    return DONE
