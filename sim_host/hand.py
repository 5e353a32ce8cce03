"""Closed-loop hand control: smooth set-point paths for the servos, stall and contact guards.

The hand follows a minimum-jerk path of set-points with velocity feed-forward (so the servo
lags little); if the lag grows past STALL_DISTANCE the hand is pushing on something it cannot
move, and the move stops there. Fingers are closed by a set-point past closed, so the squeeze
saturates at the servo's force limit, like a torque-limited gripper.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from sim_host import constants as C
from sim_host.sim import Sim

TICK = C.TIMESTEP * C.CONTROL_STEPS
_FEED_FORWARD = (C.HAND_KV + C.HAND_JOINT_DAMPING) / C.HAND_KP
_YAW_FEED_FORWARD = (C.YAW_KV + C.YAW_JOINT_DAMPING) / C.YAW_KP


@dataclass
class Motion:
    """How a move ended: reached the goal, stalled on an obstacle, or stopped by a guard."""

    reached: bool
    stalled: bool = False
    guarded: bool = False
    touched: set[int] = field(default_factory=set)  # objects the hand touched when it stopped


def wrap(angle: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def half_turn(angle: float, near: float) -> float:
    """The angle equal to ``angle`` modulo pi nearest ``near`` (the fingers are symmetric),
    kept inside the yaw joint's range."""
    out = near + math.atan2(math.sin(2 * (angle - near)), math.cos(2 * (angle - near))) / 2
    if out > C.HAND_RANGE_YAW[1] - 0.2:
        out -= math.pi
    elif out < C.HAND_RANGE_YAW[0] + 0.2:
        out += math.pi
    return out


def _min_jerk(tau: float) -> tuple[float, float]:
    """Position and velocity (per unit duration) of the minimum-jerk profile at 0 <= tau <= 1."""
    tau = min(max(tau, 0.0), 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2
    return s, ds


class Hand:
    """Drives the gantry hand and fingers of one :class:`Sim`."""

    def __init__(self, sim: Sim) -> None:
        self.sim = sim
        self.target = sim.hand()  # set-point [x, y, z, yaw]
        self.finger_target = float(sim.data.qpos[sim.finger_qpos].mean())
        self.time_steps = 0

    # --- low level --------------------------------------------------------------------------

    def sync(self) -> None:
        """Take the current pose as the set-point (after a reset)."""
        self.target = self.sim.hand()
        self.finger_target = float(self.sim.data.qpos[self.sim.finger_qpos].mean())
        self._apply(np.zeros(4))

    def _apply(self, velocity: np.ndarray) -> None:
        ctrl = self.sim.data.ctrl
        ff = np.array([_FEED_FORWARD] * 3 + [_YAW_FEED_FORWARD]) * velocity
        ctrl[self.sim.hand_act] = self.target + ff
        ctrl[self.sim.finger_act] = self.finger_target

    def tick(self, velocity: np.ndarray | None = None) -> None:
        self._apply(np.zeros(4) if velocity is None else velocity)
        mujoco.mj_step(self.sim.model, self.sim.data, C.CONTROL_STEPS)
        self.time_steps += C.CONTROL_STEPS

    def wait(self, seconds: float, until: Callable[[], bool] | None = None) -> bool:
        """Hold still for up to ``seconds``; return True if ``until`` became true first."""
        for _ in range(max(1, round(seconds / TICK))):
            self.tick()
            if until is not None and until():
                return True
        return False

    def lag(self) -> np.ndarray:
        return self.target[:3] - self.sim.hand()[:3]

    # --- moves ------------------------------------------------------------------------------

    def move(
        self,
        goal: np.ndarray | list[float],
        yaw: float | None = None,
        speed: float = C.TRAVEL_SPEED,
        guard: Callable[[], bool] | None = None,
        stall_guard: bool = True,
    ) -> Motion:
        """Move the TCP to ``goal`` (xyz) turning to ``yaw``, stopping on stall or ``guard``."""
        start = self.target.copy()
        end = start.copy()
        end[:3] = np.clip(
            np.asarray(goal, dtype=float),
            [C.HAND_RANGE_X[0], C.HAND_RANGE_Y[0], C.TCP_MIN_Z],
            [C.HAND_RANGE_X[1], C.HAND_RANGE_Y[1], C.HAND_RANGE_Z[1]],
        )
        if yaw is not None:
            end[3] = start[3] + wrap(yaw - start[3])
        delta = end - start
        dist = float(np.linalg.norm(delta[:3]))
        duration = max(
            1.875 * dist / speed,
            math.sqrt(5.77 * dist / C.TRAVEL_ACCEL),
            1.875 * abs(delta[3]) / C.YAW_SPEED,
            TICK,
        )
        steps = math.ceil(duration / TICK)
        for k in range(1, steps + 1):
            s, ds = _min_jerk(k / steps)
            self.target = start + s * delta
            self.tick(ds / duration * delta)
            if stall_guard and np.linalg.norm(self.lag()) > C.STALL_DISTANCE:
                return self._stop(stalled=True)
            if guard is not None and guard():
                return self._stop(guarded=True)
        return self._converge(guard)

    def _stop(self, stalled: bool = False, guarded: bool = False) -> Motion:
        touched = self.sim.hand_contacts()
        self.target = self.sim.hand()
        self._apply(np.zeros(4))
        return Motion(reached=False, stalled=stalled, guarded=guarded, touched=touched)

    def _converge(self, guard: Callable[[], bool] | None) -> Motion:
        for _ in range(max(1, round(C.CONVERGE_TIMEOUT / TICK))):
            err = np.linalg.norm(self.lag())
            vel = np.linalg.norm(self.sim.hand_velocity()[:3])
            if err < C.POSITION_TOLERANCE and vel < C.VELOCITY_TOLERANCE:
                return Motion(reached=True)
            self.tick()
            if guard is not None and guard():
                return self._stop(guarded=True)
        if np.linalg.norm(self.lag()) > C.STALL_DISTANCE:
            return self._stop(stalled=True)
        return Motion(reached=True)

    # --- fingers ----------------------------------------------------------------------------

    def open(self, gap: float) -> None:
        """Open the fingers to ``gap`` (between inner faces) and wait until they stop."""
        self.finger_target = min(max(gap / 2, 0.0), C.MAX_FINGER_OPENING)
        self._wait_fingers()

    def close(self) -> None:
        """Squeeze with FINGER_FORCE per finger and wait until the fingers stop."""
        self.finger_target = C.FINGER_CLOSE_TARGET
        self._wait_fingers()

    def set_fingers(self, gap: float) -> None:
        """Command an opening without waiting (fingers move during the next motion)."""
        self.finger_target = min(max(gap / 2, 0.0), C.MAX_FINGER_OPENING)

    def _wait_fingers(self) -> None:
        self.tick()
        self.tick()
        for _ in range(max(1, round(C.FINGER_SETTLE_TIMEOUT / TICK))):
            self.tick()
            if self.sim.finger_speed() < C.FINGER_SETTLE_SPEED:
                return

    # --- settling ---------------------------------------------------------------------------

    def settle(self, max_time: float = C.SETTLE_TIME_MAX) -> None:
        """Hold the hand and let objects come to rest (ends early once all are still)."""
        min_ticks = round(C.SETTLE_TIME_MIN / TICK)
        for k in range(max(1, round(max_time / TICK))):
            self.tick()
            if k >= min_ticks and self.sim.max_speed() < C.SETTLE_SPEED:
                return
