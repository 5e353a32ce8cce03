"""The push skill: a closed-loop pusher that steers an object along a short route.

The closed fingers are the pusher. Each control tick it re-reads the object's pose, aims the
pusher at the object's back side (relative to where it should go) and steers out lateral
error; when the object slips sideways or turns away, the pusher lifts and re-approaches. A
route goes around the first object in the straight path with one waypoint, because plain
bulldozing knocks neighbours over or off the table.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable

import numpy as np

from sim_host import constants as C
from sim_host.geometry import Footprint
from sim_host.hand import TICK, half_turn
from sim_host.motion import Motion
from sim_host.outcome import OK, Outcome, fail
from sim_host.parse import Skill, entity
from sim_host.regions import on_table, region_point

_DEBUG = bool(os.environ.get("SIM_DEBUG"))
PUSHER_HALF = 2 * C.FINGER_HALF_THICKNESS  # closed fingers: half thickness along the push
PUSH_Z = C.TCP_MIN_Z + 0.002  # fingertips just above the table: push low, objects don't tip

# aim() -> (unit direction to move the object, distance still to go) or None once arrived
Aim = Callable[[], tuple[np.ndarray, float] | None]


class Pusher:
    """Runs one push of one object with the moves pick and place use too (:class:`Motion`)."""

    def __init__(self, motion: Motion, obj: int) -> None:
        self.motion = motion
        self.sim = motion.sim
        self.hand = motion.hand
        self.obj = obj
        self.pushing = False
        self.approaches = 0
        self.ticks = 0

    # --- aims ---------------------------------------------------------------------------

    def aim_point(self, point: np.ndarray, tolerance: float) -> Aim:
        def aim() -> tuple[np.ndarray, float] | None:
            p = self.sim.position(self.obj)[:2]
            to = point - p
            dist = float(np.linalg.norm(to))
            return None if dist < tolerance else (to / dist, dist)

        return aim

    def aim_object(self, target: int) -> Aim:
        start = self.sim.position(target)[:2]

        def aim() -> tuple[np.ndarray, float] | None:
            if np.linalg.norm(self.sim.position(target)[:2] - start) > C.PUSH_TARGET_MOVED:
                return None  # the target started to move: they touch
            if target in self.sim.touching(self.obj):
                return None  # in contact: done, whatever the bounding boxes say
            fp, tf = self.motion.footprint(self.obj), self.motion.footprint(target)
            to = np.array([tf.x - fp.x, tf.y - fp.y])
            d = to / max(float(np.linalg.norm(to)), 1e-9)
            # bounding boxes overestimate round or turned shapes: creep on until contact
            gap = float(np.linalg.norm(to)) - fp.support(d) - tf.support(-d) - C.PUSH_TOUCH_GAP
            return d, max(gap, C.PUSH_CREEP_DISTANCE)

        return aim

    # --- route --------------------------------------------------------------------------

    def waypoint(self, goal: np.ndarray, exclude: set[int]) -> np.ndarray | None:
        """A point beside the first object in the straight corridor to ``goal``, if any."""
        sim, motion = self.sim, self.motion
        me = motion.footprint(self.obj)
        p = np.array([me.x, me.y])
        seg = goal - p
        length = float(np.linalg.norm(seg))
        if length < 1e-6:
            return None
        u = seg / length
        n = np.array([-u[1], u[0]])
        blockers: list[tuple[float, Footprint]] = []
        for k in motion.others(self.obj):
            if k in exclude or sim.spec(k).kind == "receptacle":
                continue
            f = motion.footprint(k)
            rel = np.array([f.x, f.y]) - p
            t = float(rel @ u)
            if (
                0.0 < t < length
                and abs(float(rel @ n)) < f.radius + me.radius + C.PUSH_CORRIDOR_MARGIN
            ):
                blockers.append((t, f))
        if not blockers:
            return None
        t, f = min(blockers, key=lambda item: item[0])
        centre = np.array([f.x, f.y])
        side = -1.0 if float((centre - p) @ n) > 0 else 1.0
        others = [motion.footprint(k) for k in motion.others(self.obj)]
        for sign in (side, -side):
            w = centre + sign * n * (f.radius + me.radius + C.PUSH_DETOUR_GAP)
            w -= u * min(t, f.radius + me.radius)  # pass it before its centre line
            free = all(math.hypot(w[0] - o.x, w[1] - o.y) > o.radius + me.radius for o in others)
            if free and on_table(w, me.radius):
                return w
        return None

    # --- control ------------------------------------------------------------------------

    def run(self, aim: Aim) -> str | None:
        """Push until ``aim`` says arrived; None on arrival or a failure reason."""
        sim, motion = self.sim, self.motion
        while self.ticks * TICK < C.PUSH_TIME_MAX:
            if sim.position(self.obj)[2] < C.OFF_TABLE_Z:
                return f"fell: {entity(self.obj)} went off the table"
            arrived = aim()
            if arrived is None:
                return None
            d, dist = arrived
            fp = motion.footprint(self.obj)
            p = np.array([fp.x, fp.y])
            r = fp.support(d)
            contact = p - d * (r + PUSHER_HALF)
            e = sim.hand()[:2]
            rel = e - p
            along = float(rel @ d)
            lateral = float(d[0] * rel[1] - d[1] * rel[0])
            width = fp.support(np.array([-d[1], d[0]]))
            off_line = abs(lateral) > C.PUSH_LATERAL_LIMIT * max(width, 0.01)
            if not self.pushing or along > -0.5 * r or off_line:
                reason = self.approach(p, d, r, dist)
                if reason is not None:
                    return reason
                continue
            self.tick(d, dist, contact, e)
        return "timeout"

    def approach(self, p: np.ndarray, d: np.ndarray, r: float, dist: float) -> str | None:
        """Lift, go behind the object (relative to ``d``) and lower the pusher there."""
        self.approaches += 1
        if _DEBUG:
            print(f"  approach {self.approaches}: dist={dist:.3f} t={self.ticks * TICK:.2f}")
        if self.approaches > C.PUSH_MAX_APPROACHES:
            return "timeout"
        pre = p - d * (r + PUSHER_HALF + C.PUSH_APPROACH_GAP)
        if not self.motion.reachable(pre):
            return "unreachable"
        yaw = half_turn(math.atan2(d[1], d[0]), float(self.hand.target[3]))
        self.motion.travel(pre, yaw, None)
        lowered = self.hand.move([pre[0], pre[1], PUSH_Z], speed=C.DESCEND_SPEED)
        if lowered.stalled:
            return self.motion.blocked(self.obj, lowered.touched)
        self.pushing = True
        return None

    def tick(self, d: np.ndarray, dist: float, contact: np.ndarray, e: np.ndarray) -> None:
        """One control tick: advance along ``d``, steer toward the contact line, turn."""
        hand = self.hand
        speed = float(np.clip(C.PUSH_SLOWDOWN * dist, C.PUSH_MIN_SPEED, C.PUSH_SPEED))
        normal = np.array([-d[1], d[0]])
        steer = float(np.clip(C.PUSH_GAIN_LATERAL * float((contact - e) @ normal), -speed, speed))
        velocity = d * speed + normal * steer
        new = hand.target[:2] + velocity * TICK
        lead = new - e
        if np.linalg.norm(lead) > C.PUSH_LEAD:  # anti wind-up: stay close to the real pusher
            new = e + lead / np.linalg.norm(lead) * C.PUSH_LEAD
        hand.target[:2] = new
        yaw_goal = half_turn(math.atan2(d[1], d[0]), float(hand.target[3]))
        turn = float(np.clip(yaw_goal - hand.target[3], -C.YAW_SPEED * TICK, C.YAW_SPEED * TICK))
        hand.target[3] += turn
        hand.tick(np.array([velocity[0], velocity[1], 0.0, turn / TICK]))
        self.ticks += 1

    def finish(self) -> None:
        """Back off along the push line, lift, let things settle."""
        sim, hand = self.sim, self.hand
        e = sim.hand()
        away = e[:2] - sim.position(self.obj)[:2]
        back = e[:2] + away / max(float(np.linalg.norm(away)), 1e-9) * C.PUSH_BACK_OFF
        hand.target[:3] = e[:3]
        hand.move([back[0], back[1], e[2]], speed=C.DESCEND_SPEED, stall_guard=False)
        self.motion.lift()
        hand.settle()


def push(motion: Motion, obj: int, skill: Skill) -> Outcome:
    """push(obj, to=object | region | point), judged from where the object ends up."""
    sim = motion.sim
    held = sim.held()
    if held is not None:
        return fail(f"holding {entity(held)}: place it first")
    if sim.spec(obj).kind == "receptacle":
        return fail(f"too large: {entity(obj)} is a receptacle")
    if sim.resting_on(obj) is not None or not sim.on_table(obj):
        under = sim.resting_on(obj)
        where = f"rests on {entity(under)}" if under else "is not on the table"
        return fail(f"not on the table: {entity(obj)} {where}")
    target = skill.target
    if target == obj:
        return fail(f"cannot push {entity(obj)} to itself")
    if target is not None:
        tf = motion.footprint(target)
        goal = np.array([tf.x, tf.y])
        label = entity(target)
    else:
        goal = np.array(
            skill.point if skill.point is not None else region_point(skill.region or "")
        )
        label = skill.region or "the point"
        if not on_table(goal):
            return fail("unreachable: the point is off the table")
    pusher = Pusher(motion, obj)
    motion.hand.set_fingers(0.0)
    exclude = {target} if target is not None else set()
    reason = None
    waypoint = pusher.waypoint(goal, exclude)
    if waypoint is not None:
        reason = pusher.run(pusher.aim_point(waypoint, C.PUSH_WAYPOINT_TOLERANCE))
    if reason is None:
        final = (
            pusher.aim_object(target)
            if target is not None
            else pusher.aim_point(goal, C.PUSH_TOLERANCE)
        )
        reason = pusher.run(final)
    pusher.finish()
    if sim.position(obj)[2] < C.OFF_TABLE_Z:
        return fail(f"fell: {entity(obj)} went off the table")
    if reason is not None and reason not in ("timeout",):
        return fail(reason)
    fp = motion.footprint(obj)
    p = np.array([fp.x, fp.y])
    if target is not None:
        gap = sim.gap(obj, target)
        if gap <= C.PUSH_TOUCH_TOLERANCE:
            return OK
        return fail(f"stuck: {entity(obj)} stopped {gap:.2f} m short of {label}")
    miss = float(np.linalg.norm(goal - p))
    if miss <= 2 * C.PUSH_TOLERANCE:
        return OK
    return fail(f"stuck: {entity(obj)} stopped {miss:.2f} m from {label}")
