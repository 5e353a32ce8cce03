"""A compiled scene: MuJoCo model and data plus the geometric and contact queries skills need.

Everything a skill or an observation reads about the world comes from here, and all of it is
read from the physical state (poses, contacts), never from bookkeeping of what was "done".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from sim_host import constants as C
from sim_host.catalog import ObjectSpec
from sim_host.world import (
    FINGER_GEOMS,
    FINGER_JOINTS,
    HAND_GEOMS,
    HAND_JOINTS,
    body_name,
    build_mjcf,
)

TABLE_OWNER = 0  # owner id of the table geom in contact queries
HAND_OWNER = -1  # owner id of palm and fingers
FLOOR_OWNER = -2
NO_OWNER = -3


@dataclass(frozen=True)
class Pose:
    """Placement of one object at reset: centre xy, yaw and the z of its bounding-box centre."""

    x: float
    y: float
    z: float
    yaw: float


def yaw_quat(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


class Sim:
    """One MuJoCo world built from object specs; object ids count from 1 in spec order."""

    def __init__(self, specs: Sequence[ObjectSpec]) -> None:
        self.specs: list[ObjectSpec] = list(specs)
        self.xml = build_mjcf(self.specs)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.n = len(self.specs)
        self.body_ids = np.array(
            [
                mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body_name(i + 1))
                for i in range(self.n)
            ]
        )
        self.qpos_adr = np.array([m.jnt_qposadr[m.body_jntadr[b]] for b in self.body_ids])
        self.qvel_adr = np.array([m.jnt_dofadr[m.body_jntadr[b]] for b in self.body_ids])
        self.hand_qpos = np.array([m.jnt_qposadr[self._joint(j)] for j in HAND_JOINTS])
        self.hand_qvel = np.array([m.jnt_dofadr[self._joint(j)] for j in HAND_JOINTS])
        self.finger_qpos = np.array([m.jnt_qposadr[self._joint(j)] for j in FINGER_JOINTS])
        self.finger_qvel = np.array([m.jnt_dofadr[self._joint(j)] for j in FINGER_JOINTS])
        self.hand_act = np.array([self._actuator(j) for j in HAND_JOINTS])
        self.finger_act = np.array([self._actuator(j) for j in FINGER_JOINTS])
        self.finger_geoms = tuple(self._geom(g) for g in FINGER_GEOMS)
        # owner of each geom: object id (>= 1), table, hand, floor
        owner = np.full(m.ngeom, NO_OWNER, dtype=np.int64)
        body_to_obj = {int(b): i + 1 for i, b in enumerate(self.body_ids)}
        for g in range(m.ngeom):
            obj = body_to_obj.get(int(m.geom_bodyid[g]))
            if obj is not None:
                owner[g] = obj
        owner[self._geom("table")] = TABLE_OWNER
        owner[self._geom("floor")] = FLOOR_OWNER
        for g in HAND_GEOMS:
            owner[self._geom(g)] = HAND_OWNER
        self.geom_owner = owner
        self.half = np.array([s.half_extents for s in self.specs]).reshape(self.n, 3)

    def _joint(self, name: str) -> int:
        return mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)

    def _actuator(self, name: str) -> int:
        return mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)

    def _geom(self, name: str) -> int:
        return mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, name)

    # --- object state ---------------------------------------------------------------------

    def spec(self, obj: int) -> ObjectSpec:
        return self.specs[obj - 1]

    def position(self, obj: int) -> np.ndarray:
        return self.data.xpos[self.body_ids[obj - 1]].copy()

    def com(self, obj: int) -> np.ndarray:
        """Centre of mass (differs from the bounding-box centre for triangles and compounds)."""
        return self.data.xipos[self.body_ids[obj - 1]].copy()

    def rotation(self, obj: int) -> np.ndarray:
        return self.data.xmat[self.body_ids[obj - 1]].reshape(3, 3).copy()

    def yaw(self, obj: int) -> float:
        r = self.data.xmat[self.body_ids[obj - 1]]
        return math.atan2(r[3], r[0])

    def tilt(self, obj: int) -> float:
        """Angle between the object's own up axis and world +z."""
        r = self.data.xmat[self.body_ids[obj - 1]]
        return math.acos(max(-1.0, min(1.0, float(r[8]))))

    def world_half(self, obj: int) -> np.ndarray:
        """Half size of the world-axis box around the object's (rotated) bounding box."""
        return np.abs(self.rotation(obj)) @ self.half[obj - 1]

    def bottom(self, obj: int) -> float:
        return float(self.position(obj)[2] - self.world_half(obj)[2])

    def top(self, obj: int) -> float:
        return float(self.position(obj)[2] + self.world_half(obj)[2])

    def speed(self, obj: int) -> float:
        adr = self.qvel_adr[obj - 1]
        return float(np.linalg.norm(self.data.qvel[adr : adr + 3]))

    def set_pose(self, obj: int, pose: Pose) -> None:
        """Put an object somewhere at rest. Only reset and explicit 'move' disturbances call it."""
        adr, vadr = self.qpos_adr[obj - 1], self.qvel_adr[obj - 1]
        self.data.qpos[adr : adr + 3] = (pose.x, pose.y, pose.z)
        self.data.qpos[adr + 3 : adr + 7] = yaw_quat(pose.yaw)
        self.data.qvel[vadr : vadr + 6] = 0.0

    def add_velocity(self, obj: int, velocity: Sequence[float]) -> None:
        vadr = self.qvel_adr[obj - 1]
        self.data.qvel[vadr : vadr + len(velocity)] += np.asarray(velocity, dtype=float)

    def objects(self) -> range:
        return range(1, self.n + 1)

    # --- hand state -----------------------------------------------------------------------

    def hand(self) -> np.ndarray:
        """[x, y, z, yaw] of the tool centre point (between the fingertips' centres)."""
        return self.data.qpos[self.hand_qpos].copy()

    def hand_velocity(self) -> np.ndarray:
        return self.data.qvel[self.hand_qvel].copy()

    def finger_gap(self) -> float:
        """Distance between the fingers' inner faces."""
        return float(self.data.qpos[self.finger_qpos].sum())

    def finger_speed(self) -> float:
        return float(np.abs(self.data.qvel[self.finger_qvel]).max())

    # --- contacts -------------------------------------------------------------------------

    def gap(self, a: int, b: int, limit: float = 0.1) -> float:
        """Smallest distance between the surfaces of objects ``a`` and ``b`` (capped at
        ``limit``), from MuJoCo's geometry: exact for round and turned shapes alike."""
        ga = np.flatnonzero(self.geom_owner == a)
        gb = np.flatnonzero(self.geom_owner == b)
        return min(
            (mujoco.mj_geomDistance(self.model, self.data, int(i), int(j), limit, None)
             for i in ga for j in gb),
            default=limit,
        )  # fmt: skip

    def contact_owners(self) -> np.ndarray:
        """(ncon, 2) owner ids of the two geoms of every active contact."""
        ncon = self.data.ncon
        if ncon == 0:
            return np.zeros((0, 2), dtype=np.int64)
        return self.geom_owner[self.data.contact.geom[:ncon]]

    def touching(self, obj: int) -> set[int]:
        """Owners in contact with ``obj`` (objects, TABLE_OWNER, HAND_OWNER, FLOOR_OWNER)."""
        pairs = self.contact_owners()
        out: set[int] = set()
        for a, b in pairs:
            if a == obj and b != obj:
                out.add(int(b))
            elif b == obj and a != obj:
                out.add(int(a))
        return out

    def hand_contacts(self) -> set[int]:
        """Objects (ids >= 1) touching the palm or a finger."""
        pairs = self.contact_owners()
        out: set[int] = set()
        for a, b in pairs:
            if a == HAND_OWNER and b >= 1:
                out.add(int(b))
            elif b == HAND_OWNER and a >= 1:
                out.add(int(a))
        return out

    def finger_contacts(self) -> tuple[set[int], set[int]]:
        """Objects touching the left and the right finger."""
        ncon = self.data.ncon
        left: set[int] = set()
        right: set[int] = set()
        if ncon == 0:
            return left, right
        geoms = self.data.contact.geom[:ncon]
        fl, fr = self.finger_geoms
        for g1, g2 in geoms:
            for finger, other in ((g1, g2), (g2, g1)):
                owner = int(self.geom_owner[other])
                if owner < 1:
                    continue
                if finger == fl:
                    left.add(owner)
                elif finger == fr:
                    right.add(owner)
        return left, right

    def held(self) -> int | None:
        """The object squeezed between both fingers, if any (lowest id if several)."""
        left, right = self.finger_contacts()
        both = sorted(left & right)
        return both[0] if both else None

    def supports(self, obj: int) -> list[tuple[int, float]]:
        """(owner, normal force) of every contact that holds ``obj`` up, strongest first."""
        ncon = self.data.ncon
        found: dict[int, float] = {}
        if ncon == 0:
            return []
        geoms = self.data.contact.geom[:ncon]
        frames = self.data.contact.frame[:ncon]
        force = np.zeros(6)
        for i in range(ncon):
            o1, o2 = int(self.geom_owner[geoms[i, 0]]), int(self.geom_owner[geoms[i, 1]])
            if obj not in (o1, o2) or o1 == o2:
                continue
            other = o2 if o1 == obj else o1
            if other == HAND_OWNER:
                continue
            normal = frames[i, :3]  # points from geom1 to geom2
            if abs(normal[2]) < C.SUPPORT_NORMAL_Z:
                continue
            # the support is the one below: normal from it to obj points up
            up = normal[2] if o2 == obj else -normal[2]
            if up <= 0:
                continue
            mujoco.mj_contactForce(self.model, self.data, i, force)
            found[other] = found.get(other, 0.0) + abs(float(force[0]))
        return sorted(found.items(), key=lambda item: -item[1])

    def resting_on(self, obj: int) -> int | None:
        """Object id ``obj`` rests on; None on the table, held, or not resting on anything."""
        sup = self.supports(obj)
        if not sup or any(owner in (TABLE_OWNER, FLOOR_OWNER) for owner, _ in sup):
            return None
        objects = [owner for owner, _ in sup if owner >= 1]
        return objects[0] if objects else None

    def on_table(self, obj: int) -> bool:
        return any(owner == TABLE_OWNER for owner, _ in self.supports(obj))

    def max_speed(self) -> float:
        if self.n == 0:
            return 0.0
        return max(self.speed(obj) for obj in self.objects())
