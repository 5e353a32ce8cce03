"""TabletopEnv: reset a scene, run text skills on the physics, observe, disturb, render.

This is the whole physics half of the simulator behind one small API; the bus service wraps
it. Runs are deterministic: the same seed (or scene) and the same skills give the same state.
"""

from __future__ import annotations

import math
import uuid

import mujoco
import numpy as np

from bus.sim_client import WorldChanged
from bus.sim_messages import Disturbance, Observation, ResetRequest, Scene, SkillResult
from sim_host import constants as C
from sim_host.geometry import free_point, spiral
from sim_host.hand import Hand
from sim_host.observe import observe
from sim_host.parse import entity, parse_skill
from sim_host.regions import on_table
from sim_host.render import Camera
from sim_host.scene import Placement, sample_scene, scene_placements
from sim_host.sim import Pose, Sim
from sim_host.skills import Skills

RESET_DROP = 0.0005  # objects start this far above their support and settle onto it
MOVE_SEARCH_RADIUS = 0.1  # a 'move' disturbance looks this far for free room
HAND_CLEARANCE = 0.01  # a moved object keeps this far from the fingers


class TabletopEnv:
    """One robot's tabletop world."""

    def __init__(self, robot: str = "sim") -> None:
        self.robot = robot
        self.sim: Sim | None = None
        self.hand: Hand | None = None
        self.skills: Skills | None = None
        self.camera: Camera | None = None
        self.steps = 0
        self.disturbances = 0
        self.world = ""
        self.reset()

    # --- reset ----------------------------------------------------------------------------

    def reset(
        self,
        seed: int = 0,
        n_objects: int = 5,
        scene: Scene | None = None,
        *,
        n_household: int = 0,
        n_receptacles: int = 0,
    ) -> Observation:
        """A seeded random scene of ``n_objects`` (blocks unless ``n_household`` of them are
        household objects, plus ``n_receptacles``), or the explicit ``scene``."""
        if scene is not None:
            placements = scene_placements(scene, seed)
        else:
            placements = sample_scene(seed, n_objects, n_household, n_receptacles)
        self._build(placements)
        return self.observe()

    def reset_request(self, request: ResetRequest) -> Observation:
        return self.reset(
            request.seed,
            request.objects,
            request.scene,
            n_household=request.household,
            n_receptacles=request.receptacles,
        )

    def _build(self, placements: list[Placement]) -> None:
        if self.camera is not None:
            self.camera.close()
        sim = Sim([p.spec for p in placements])
        zs: dict[int, float] = {}

        def centre_z(i: int) -> float:
            if i in zs:
                return zs[i]
            p = placements[i]
            hz = p.spec.half_extents[2]
            if p.on is None:
                z = hz + RESET_DROP
            else:
                base = placements[p.on]
                base_z = centre_z(p.on)
                if base.spec.kind == "receptacle":
                    z = base_z + base.spec.interior[2] + hz + RESET_DROP  # type: ignore[index]
                else:
                    z = base_z + base.spec.half_extents[2] + hz + RESET_DROP
            zs[i] = z
            return z

        for i, p in enumerate(placements):
            sim.set_pose(i + 1, Pose(p.x, p.y, centre_z(i), p.yaw))
        sim.data.qpos[sim.hand_qpos] = [*C.HOME, 0.0]
        sim.data.qpos[sim.finger_qpos] = C.MAX_FINGER_OPENING / 2
        mujoco.mj_forward(sim.model, sim.data)
        hand = Hand(sim)
        hand.sync()
        hand.settle(C.RESET_SETTLE_TIME)
        sim.data.time = 0.0
        self.sim, self.hand = sim, hand
        self.skills = Skills(sim, hand)
        self.camera = Camera(sim)
        self.steps = 0
        self.disturbances = 0
        self.world = uuid.uuid4().hex[:12]  # a new table: what ran before no longer applies

    # --- skills ---------------------------------------------------------------------------

    @property
    def n_objects(self) -> int:
        return self._sim().n

    def _sim(self) -> Sim:
        assert self.sim is not None, "reset() first"
        return self.sim

    def do(self, text: str, world: str = "") -> SkillResult:
        """Run one skill given as text; ValueError if the text is malformed or names an
        object that does not exist, WorldChanged if ``world`` is set and names another table
        than this one. A skill that runs but fails returns ok=False."""
        if world and world != self.world:
            raise WorldChanged(
                f"world changed: this table is {self.world}, not {world} (the sim was reset or "
                "restarted since)"
            )
        skill = parse_skill(text, self.n_objects)
        assert self.skills is not None
        outcome = self.skills.run(skill)
        self.steps += 1
        return SkillResult(
            skill=skill.describe(), ok=outcome.ok, reason=outcome.reason, observation=self.observe()
        )

    def observe(self) -> Observation:
        return observe(self._sim(), self.robot, self.steps, self.disturbances, self.world)

    # --- disturbances ---------------------------------------------------------------------

    def disturb(self, disturbance: Disturbance) -> Observation:
        """Apply an outside push (a velocity change) or move (a new resting place)."""
        sim = self._sim()
        hand = self.hand
        assert hand is not None
        obj = disturbance.object
        if not 1 <= obj <= sim.n:
            raise ValueError(f"unknown object {obj} (this scene has <obj_1> to <obj_{sim.n}>)")
        if disturbance.kind == "push":
            impulse = disturbance.impulse
            if impulse is None or len(impulse) != 2 or not all(math.isfinite(v) for v in impulse):
                raise ValueError(f"a push needs impulse [vx, vy] in m/s, got {impulse}")
            if (speed := math.hypot(*impulse)) > C.MAX_PUSH_SPEED:
                raise ValueError(
                    f"push impulse {list(impulse)} is {speed:.3g} m/s; at most "
                    f"{C.MAX_PUSH_SPEED:g} m/s"
                )
            sim.add_velocity(obj, [float(impulse[0]), float(impulse[1]), 0.0])
        elif disturbance.kind == "move":
            self._move(obj, disturbance.to)
        else:
            raise ValueError(f"unknown disturbance kind {disturbance.kind!r} (known: push, move)")
        self.disturbances += 1
        hand.settle()
        return self.observe()

    def _move(self, obj: int, to: list[float] | None) -> None:
        sim = self._sim()
        hand = self.hand
        assert hand is not None and self.skills is not None
        if to is None or len(to) != 2 or not all(math.isfinite(v) for v in to):
            raise ValueError(f"a move needs to = [x, y] in metres, got {to}")
        if not on_table(to):
            raise ValueError(f"move target {list(to)} is off the table")
        if sim.held() == obj:  # someone takes it out of the hand
            hand.open(2 * C.MAX_FINGER_OPENING)
        f = self.skills.footprint(obj)
        others = [self.skills.footprint(k) for k in sim.objects() if k != obj]
        spot = free_point(
            spiral(to, MOVE_SEARCH_RADIUS, C.PLACE_SEARCH_STEP),
            f.radius,
            others,
            C.PLACE_FREE_GAP / 2,
            allowed=lambda q: on_table(q, f.radius) and not _under_hand(sim, q, obj),
        )
        if spot is None:
            raise ValueError(f"no free room near {list(to)} to move {entity(obj)} to")
        hz = sim.half[obj - 1][2]
        sim.set_pose(obj, Pose(spot[0], spot[1], float(hz) + RESET_DROP, sim.yaw(obj)))
        mujoco.mj_forward(sim.model, sim.data)

    # --- camera ---------------------------------------------------------------------------

    def render(
        self, width: int = 320, height: int = 240, camera: str = "top", segmentation: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        assert self.camera is not None
        return self.camera.render(width, height, camera, segmentation)

    def close(self) -> None:
        if self.camera is not None:
            self.camera.close()


def _under_hand(sim: Sim, point: tuple[float, float], obj: int) -> bool:
    """Whether ``obj`` set down at ``point`` would intersect the fingers hanging there."""
    hand = sim.hand()
    height = 2 * float(sim.half[obj - 1][2])
    if hand[2] - C.FINGER_TIP_DEPTH > height + HAND_CLEARANCE:
        return False
    reach = sim.finger_gap() / 2 + 2 * C.FINGER_HALF_THICKNESS
    radius = float(np.hypot(*sim.half[obj - 1][:2]))
    return math.hypot(point[0] - hand[0], point[1] - hand[1]) < radius + reach + HAND_CLEARANCE
