"""Skills as closed-loop controllers on the physics: pick, place (on / in / at), push.

Each skill drives the hand through the servos of :class:`sim_host.hand.Hand`, watches the
physical state while it does (servo lag, contacts), and returns an :class:`Outcome` judged
from the physical state afterwards. Nothing is welded, and no object pose is ever written.
"""

from __future__ import annotations

import math

import numpy as np

from sim_host import constants as C
from sim_host.catalog import MAX_GRASP_WIDTH, GraspAxis
from sim_host.geometry import Footprint, first_free, point_distance, separation, spiral
from sim_host.hand import TICK, half_turn, wrap
from sim_host.motion import ON_TOP_SLACK, Motion
from sim_host.outcome import OK, Outcome, fail
from sim_host.parse import Skill, entity
from sim_host.push import push as push_skill
from sim_host.regions import on_table, region_point
from sim_host.sim import HAND_OWNER, TABLE_OWNER

CLEAR_ENOUGH = 0.03  # finger clearance beyond which grasp candidates count as equal
TILTED = 0.3  # rad: objects tilted more than this are grasped by their rotated bounding box
GRASP_SHIFT_MAX = C.GRASP_CLEARANCE - 0.004  # TCP offset toward the freer finger, at most
PLACE_TURNS = (0.0, math.pi / 2, -math.pi / 2, math.pi / 4, -math.pi / 4)  # hand turns tried


class Skills(Motion):
    """The skill controllers of one scene."""

    # --- pick -----------------------------------------------------------------------------

    def _grasp_choice(self, obj: int) -> tuple[float, np.ndarray, float]:
        """Hand yaw, TCP point and object width of the grasp whose fingers clear neighbours
        most; the TCP may shift a little toward the freer finger (GRASP_SHIFT_MAX)."""
        spec = self.sim.spec(obj)
        axes = spec.grasp_axes if self.sim.tilt(obj) < TILTED else self._tilted_axes(obj)
        yaw0 = self.sim.yaw(obj) if self.sim.tilt(obj) < TILTED else 0.0
        p = self.sim.position(obj)[:2]
        c, s = math.cos(yaw0), math.sin(yaw0)
        neighbours = [self.footprint(k) for k in self.others(obj)]
        current = float(self.hand.target[3])
        finger_r = math.hypot(C.FINGER_HALF_THICKNESS, C.FINGER_HALF_WIDTH)
        best: tuple[tuple[float, float, float], float, np.ndarray, float] | None = None
        for axis in axes:
            off = axis.offset
            centre = p + np.array([c * off[0] - s * off[1], s * off[0] + c * off[1]])
            yaw = half_turn(yaw0 + axis.angle, current)
            d = np.array([math.cos(yaw), math.sin(yaw)])
            reach = axis.width / 2 + C.GRASP_CLEARANCE + C.FINGER_HALF_THICKNESS
            room = []
            for side in (1.0, -1.0):
                finger = centre + side * reach * d
                dists = [point_distance(f, finger) - finger_r for f in neighbours]
                room.append(min([CLEAR_ENOUGH, *dists]))
            shift = float(np.clip((room[0] - room[1]) / 2, -GRASP_SHIFT_MAX, GRASP_SHIFT_MAX))
            clearance = min(room[0] - shift, room[1] + shift)
            key = (round(min(clearance, CLEAR_ENOUGH), 3), -axis.width, -abs(wrap(yaw - current)))
            if best is None or key > best[0]:
                best = (key, yaw, centre + shift * d, axis.width)
        assert best is not None
        return best[1], best[2], best[3]

    def _tilted_axes(self, obj: int) -> tuple[GraspAxis, ...]:
        """Grasps of a toppled object: squeeze along the horizontal projections of its two
        most horizontal body axes, across its rotated bounding box (world frame, yaw 0)."""
        r = self.sim.rotation(obj)
        half = self.sim.half[obj - 1]
        vertical = int(np.argmax(np.abs(r[2, :])))
        out = []
        for i in range(3):
            if i == vertical or np.linalg.norm(r[:2, i]) < 1e-6:
                continue
            u = r[:2, i] / np.linalg.norm(r[:2, i])
            width = 2 * float(np.abs(u @ r[:2, :]) @ half)
            if width <= MAX_GRASP_WIDTH:
                out.append(GraspAxis(math.atan2(u[1], u[0]), (0.0, 0.0), width))
        return tuple(out) or self.sim.spec(obj).grasp_axes

    def grasp_height(self, obj: int) -> float:
        z = float(self.sim.position(obj)[2])
        if self.sim.tilt(obj) < TILTED:
            z += self.sim.spec(obj).grasp_z
        bottom, top = self.sim.bottom(obj), self.sim.top(obj)
        return max(
            z,
            max(bottom, 0.0) + C.FINGER_TIP_DEPTH + C.TIP_MARGIN,
            top + C.PALM_CLEARANCE - C.FINGER_REACH,
            C.TCP_MIN_Z,
        )

    def pick(self, obj: int) -> Outcome:
        sim, hand = self.sim, self.hand
        held = sim.held()
        if held is not None:
            return fail(f"already holding {entity(held)}")
        spec = sim.spec(obj)
        if not spec.grasp_axes:
            widest = 2 * min(spec.half_extents[:2])
            return fail(
                f"too large: {entity(obj)} is {widest:.2f} m wide, "
                f"the gripper opens {2 * C.MAX_FINGER_OPENING:.2f} m"
            )
        p = sim.position(obj)
        if p[2] < C.OFF_TABLE_Z or not self.reachable(p[:2]):
            return fail("unreachable")
        yaw, centre, width = self._grasp_choice(obj)
        zg = self.grasp_height(obj)
        hand.set_fingers(width + 2 * C.GRASP_CLEARANCE)
        self.travel(centre, yaw, None)
        hand.open(width + 2 * C.GRASP_CLEARANCE)

        def bumped() -> bool:  # the hand touched something other than the target
            return bool(sim.hand_contacts() - {obj})

        motion = hand.move([centre[0], centre[1], zg], speed=C.DESCEND_SPEED, guard=bumped)
        if motion.stalled or motion.guarded:
            reason = self.blocked(obj, motion.touched)
            self.lift()
            return fail(reason)
        start_bottom = sim.bottom(obj)
        hand.close()
        left, right = sim.finger_contacts()
        if obj not in left or obj not in right:
            both = sorted((left & right) - {obj})
            reason = f"blocked: {entity(both[0])} is in the way" if both else "missed"
            hand.open(width + 2 * C.GRASP_CLEARANCE)
            self.lift()
            return fail(reason)
        lift = max(self.transit_z(obj), zg + C.LIFT_HEIGHT)
        motion = hand.move([centre[0], centre[1], lift], speed=C.DESCEND_SPEED)
        if motion.stalled:
            return fail(self.blocked(obj, motion.touched))
        hand.wait(2 * TICK)
        if sim.held() != obj or sim.bottom(obj) - start_bottom < C.LIFT_CHECK:
            return fail("slipped")
        return OK

    # --- place ----------------------------------------------------------------------------

    def _turn_for(
        self, obj: int, xy: np.ndarray, surface: float, support: int, preferred: float
    ) -> float:
        """The hand turn whose held-object and finger footprints at ``xy`` clear neighbours most;
        ``preferred`` (e.g. lining a block up with the one below) wins when it clears enough."""
        sim = self.sim
        tcp = sim.hand()
        held_fp = self.footprint(obj)
        offset = np.array([held_fp.x, held_fp.y]) - tcp[:2]
        neighbours = [
            self.footprint(k)
            for k in self.others(obj, support)
            if sim.top(k) > surface + ON_TOP_SLACK / 5
        ]
        reach = sim.finger_gap() / 2 + C.RELEASE_OPENING + C.FINGER_HALF_THICKNESS
        best: tuple[tuple[float, bool, float], float] | None = None
        for delta in (preferred, *PLACE_TURNS):
            c, s = math.cos(delta), math.sin(delta)
            rotated = np.array([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]])
            centre = np.asarray(xy, dtype=float)
            tcp_xy = centre - rotated
            yaw = float(tcp[3]) + delta
            shapes = [Footprint(centre[0], centre[1], held_fp.yaw + delta, held_fp.hx, held_fp.hy)]
            axis = np.array([math.cos(yaw), math.sin(yaw)])
            for side in (-1.0, 1.0):
                f = tcp_xy + side * reach * axis
                shapes.append(
                    Footprint(f[0], f[1], yaw, C.FINGER_HALF_THICKNESS, C.FINGER_HALF_WIDTH)
                )
            clearance = min((separation(a, b) for a in shapes for b in neighbours), default=1.0)
            key = (round(min(clearance, C.PLACE_FREE_GAP), 3), delta == preferred, -abs(delta))
            if best is None or key > best[0]:
                best = (key, delta)
        assert best is not None
        return best[1]

    def _put_down(
        self,
        obj: int,
        xy: np.ndarray,
        surface: float,
        support: int,
        preferred_turn: float = 0.0,
        by_com: bool = False,
    ) -> Outcome | None:
        """Carry the held ``obj`` over ``xy``, lower it onto ``surface`` of ``support`` (an
        object id or TABLE_OWNER) and let go; None when released, else the failure. With
        ``by_com`` the object's centre of mass (not its box centre) goes over ``xy``."""
        sim, hand = self.sim, self.hand
        point = sim.com if by_com else sim.position
        turn = self._turn_for(obj, xy, surface, support, preferred_turn)
        tcp = sim.hand()
        offset = point(obj)[:2] - tcp[:2]
        c, s = math.cos(turn), math.sin(turn)
        offset = np.array([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]])
        goal = np.asarray(xy, dtype=float) - offset
        if not self.reachable(goal):
            return fail("unreachable")
        yaw = float(hand.target[3]) + turn
        if not C.HAND_RANGE_YAW[0] + 0.1 < yaw < C.HAND_RANGE_YAW[1] - 0.1:
            yaw -= math.copysign(
                math.pi, yaw
            )  # same footprint: boxes are symmetric under a half turn
        self.travel(goal, yaw, obj)
        # closed loop: correct for how the object actually sits in the fingers now
        offset = point(obj)[:2] - sim.hand()[:2]
        goal = np.asarray(xy, dtype=float) - offset
        hand.move([goal[0], goal[1], float(hand.target[2])], stall_guard=False)
        if sim.held() != obj:
            return fail("slipped")
        below = sim.hand()[2] - sim.bottom(obj)
        release_z = surface + below + C.PLACE_GAP
        allowed = {support, HAND_OWNER}

        def touched() -> bool:
            return bool(sim.touching(obj) - {HAND_OWNER})

        motion = hand.move(
            [goal[0], goal[1], release_z + 0.03], speed=C.DESCEND_SPEED, guard=touched
        )
        if not motion.guarded and not motion.stalled:
            motion = hand.move([goal[0], goal[1], release_z], speed=C.PLACE_SPEED, guard=touched)
        hit = sorted(k for k in sim.touching(obj) | motion.touched if k not in allowed and k != obj)
        if motion.stalled or hit:
            self.lift(held=obj)
            if hit and hit[0] >= 1:
                return fail(f"blocked: {entity(hit[0])} is in the way")
            return fail("blocked")
        hand.open(sim.finger_gap() + 2 * C.RELEASE_OPENING)
        self.lift()
        hand.settle()
        if sim.held() == obj:
            return fail(f"stuck: {entity(obj)} stayed in the gripper")
        return None

    def _align(self, obj: int, target: int) -> float:
        """Hand turn that lines a held block up with the block below (same shape only)."""
        a, b = self.sim.spec(obj), self.sim.spec(target)
        period = {"cube": math.pi / 2, "bar": math.pi, "triangle": 2 * math.pi / 3}.get(a.shape)
        if a.kind != "block" or b.kind != "block" or a.shape != b.shape or period is None:
            return 0.0
        delta = self.sim.yaw(target) - self.sim.yaw(obj)
        delta -= period * round(delta / period)
        return delta

    def _holding_check(self, obj: int) -> Outcome | None:
        held = self.sim.held()
        if held != obj:
            extra = f" (holding {entity(held)})" if held is not None else ""
            return fail(f"not holding {entity(obj)}{extra}")
        return None

    def place_on(self, obj: int, target: int) -> Outcome:
        if (bad := self._holding_check(obj)) is not None:
            return bad
        if target == obj:
            return fail(f"cannot place {entity(obj)} on itself")
        if self.sim.spec(target).kind == "receptacle":
            return self.place_in(obj, target)
        covering = self.above_of(target)
        if covering:
            return fail(f"blocked: {entity(covering[0])} is on top of {entity(target)}")
        xy = self.sim.com(target)[:2]
        turn = self._align(obj, target)
        result = self._put_down(obj, xy, self.sim.top(target), target, turn, by_com=True)
        if result is not None:
            return result
        support = self.sim.resting_on(obj)
        if support == target:
            return OK
        if support is None:
            return fail(f"fell: {entity(obj)} is not on {entity(target)}")
        return fail(f"fell: {entity(obj)} landed on {entity(support)}, not {entity(target)}")

    def _inside(self, obj: int, receptacle: int) -> bool:
        spec = self.sim.spec(receptacle)
        ix, iy, _ = spec.interior  # type: ignore[misc]
        f = self.footprint(receptacle)
        inner = Footprint(f.x, f.y, f.yaw, ix, iy)
        rim = self.sim.top(receptacle)
        return inner.contains(self.sim.position(obj)) and self.sim.bottom(obj) < rim

    def place_in(self, obj: int, receptacle: int) -> Outcome:
        if (bad := self._holding_check(obj)) is not None:
            return bad
        spec = self.sim.spec(receptacle)
        if spec.kind != "receptacle":
            return fail(f"not a receptacle: {entity(receptacle)} is a {spec.name}")
        ix, iy, floor = spec.interior  # type: ignore[misc]
        f = self.footprint(receptacle)
        contents = [
            self.footprint(k) for k in self.others(obj, receptacle) if self._inside(k, receptacle)
        ]
        room = Footprint(f.x, f.y, f.yaw, ix - C.RECEPTACLE_WALL_GAP, iy - C.RECEPTACLE_WALL_GAP)
        # pack from one inner corner, so later things still find room beside earlier ones
        ax, ay = f.axes()
        corner = np.array([f.x, f.y]) - ax * ix - ay * iy
        found = self._spot(
            obj, corner, 2 * math.hypot(ix, iy), room, contents, C.PLACE_FREE_GAP / 2
        )
        if found is None:  # no floor left: lay it on the flattest thing already inside
            inside = [k for k in self.others(obj, receptacle) if self._inside(k, receptacle)]
            if not inside:
                return fail(f"full: no room for {entity(obj)} in {entity(receptacle)}")
            inside.sort(key=lambda k: -self.sim.half[k - 1][0] * self.sim.half[k - 1][1])
            for base in inside:  # flattest first; a neighbour may block the fingers
                result = self._put_down(obj, self.sim.position(base)[:2], self.sim.top(base), base)
                if result is None or not result.reason.startswith("blocked"):
                    break
            if result is not None:
                return result
            if self._inside(obj, receptacle):
                return OK
            return fail(f"missed: {entity(obj)} is not in {entity(receptacle)}")
        spot, turn = found
        surface = float(self.sim.position(receptacle)[2]) + floor
        result = self._put_down(obj, np.array(spot), surface, receptacle, turn)
        if result is not None:
            return result
        if self._inside(obj, receptacle):
            return OK
        return fail(f"missed: {entity(obj)} is not in {entity(receptacle)}")

    def _spot(
        self,
        obj: int,
        centre: tuple[float, float] | np.ndarray,
        radius: float,
        room: Footprint,
        others: list[Footprint],
        gap: float,
    ) -> tuple[tuple[float, float], float] | None:
        """Nearest free point to ``centre`` (and the hand turn) for the held ``obj`` and the
        open fingers around it, inside ``room`` and ``gap`` clear of ``others``."""
        fp = self.footprint(obj)
        hand_yaw = float(self.sim.hand()[3])
        reach = self.sim.finger_gap() / 2 + C.RELEASE_OPENING + 2 * C.FINGER_HALF_THICKNESS
        shapes = [
            [(fp.yaw + turn, fp.hx, fp.hy), (hand_yaw + turn, reach, C.FINGER_HALF_WIDTH)]
            for turn in PLACE_TURNS
        ]
        points = spiral(centre, radius, C.PLACE_SEARCH_STEP)
        found = first_free(points, shapes, others, gap, room)
        if found is None:
            return None
        return found[0], PLACE_TURNS[found[1]]

    def _table_spot(
        self, obj: int, point: np.ndarray, radius: float
    ) -> tuple[tuple[float, float], float] | None:
        others = [self.footprint(k) for k in self.others(obj)]
        room = Footprint(
            0.0,
            0.0,
            0.0,
            C.TABLE_HALF_X - C.TABLE_EDGE_MARGIN,
            C.TABLE_HALF_Y - C.TABLE_EDGE_MARGIN,
        )
        return self._spot(obj, point, radius, room, others, C.PLACE_FREE_GAP)

    def place_at(
        self, obj: int, point: np.ndarray, label: str, radius: float = C.PLACE_SEARCH_RADIUS
    ) -> Outcome:
        if (bad := self._holding_check(obj)) is not None:
            return bad
        if not on_table(point):
            return fail(f"unreachable: {label} is off the table")
        found = self._table_spot(obj, point, radius)
        if found is None:
            return fail(f"no room at {label}")
        spot, turn = found
        result = self._put_down(obj, np.array(spot), 0.0, TABLE_OWNER, turn)
        if result is not None:
            return result
        if not self.sim.on_table(obj) or self.sim.resting_on(obj) is not None:
            return fail(f"fell: {entity(obj)} is not flat on the table")
        miss = float(np.linalg.norm(self.sim.position(obj)[:2] - np.array(spot)))
        if miss > C.PLACE_AT_TOLERANCE:
            return fail(f"missed: {entity(obj)} landed {miss:.2f} m from {label}")
        return OK

    def place_on_table(self, obj: int) -> Outcome:
        if (bad := self._holding_check(obj)) is not None:
            return bad
        here = self.sim.position(obj)[:2]
        return self.place_at(obj, here, "the table", radius=0.3)

    # --- push -----------------------------------------------------------------------------

    def push(self, obj: int, skill: Skill) -> Outcome:
        return push_skill(self, obj, skill)

    # --- dispatch -------------------------------------------------------------------------

    def run(self, skill: Skill) -> Outcome:
        if skill.verb == "pick":
            return self.pick(skill.obj)
        if skill.verb == "push":
            return self.push(skill.obj, skill)
        if skill.relation == "on":
            if skill.table:
                return self.place_on_table(skill.obj)
            return self.place_on(skill.obj, skill.target)  # type: ignore[arg-type]
        if skill.relation == "in":
            return self.place_in(skill.obj, skill.target)  # type: ignore[arg-type]
        if skill.target is not None:  # place at <obj>: next to it is not defined; put it on it
            return self.place_on(skill.obj, skill.target)
        point = np.array(
            skill.point if skill.point is not None else region_point(skill.region or "")
        )
        return self.place_at(skill.obj, point, skill.region or f"[{point[0]:.2f}, {point[1]:.2f}]")


__all__ = ["OK", "Outcome", "Skills", "fail"]
