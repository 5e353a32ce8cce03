"""What pick, place and push share: the scene's footprints and the hand's safe moves.

Its own module so that the skills (sim_host/skills.py) and the pusher (sim_host/push.py) both
stand on it instead of on each other.
"""

from __future__ import annotations

import numpy as np

from sim_host import constants as C
from sim_host.geometry import Footprint
from sim_host.hand import Hand
from sim_host.parse import entity
from sim_host.sim import Sim

ON_TOP_SLACK = 0.01  # an object whose bottom is this close to another's top may rest on it
REACH_MARGIN = 0.02  # m kept inside the hand's range on every side


class Motion:
    """The geometry and the hand moves of one scene, for the skill controllers."""

    def __init__(self, sim: Sim, hand: Hand) -> None:
        self.sim = sim
        self.hand = hand

    # --- geometry -------------------------------------------------------------------------

    def footprint(self, obj: int) -> Footprint:
        p, h = self.sim.position(obj), self.sim.half[obj - 1]
        return Footprint(float(p[0]), float(p[1]), self.sim.yaw(obj), float(h[0]), float(h[1]))

    def others(self, *exclude: int) -> list[int]:
        return [k for k in self.sim.objects() if k not in exclude]

    def transit_z(self, held: int | None = None) -> float:
        """A height at which the hand (and what it holds) clears every object."""
        tops = [self.sim.top(k) for k in self.others(*(h for h in [held] if h))]
        below = C.FINGER_TIP_DEPTH
        if held is not None:
            below = max(below, self.sim.hand()[2] - self.sim.bottom(held))
        return max([0.0, *tops]) + below + C.TRANSIT_CLEARANCE

    def above_of(self, obj: int) -> list[int]:
        """Objects resting on ``obj`` (from contacts)."""
        return [k for k in self.others(obj) if self.sim.resting_on(k) == obj]

    def reachable(self, xy: np.ndarray) -> bool:
        return (
            C.HAND_RANGE_X[0] + REACH_MARGIN <= xy[0] <= C.HAND_RANGE_X[1] - REACH_MARGIN
            and C.HAND_RANGE_Y[0] + REACH_MARGIN <= xy[1] <= C.HAND_RANGE_Y[1] - REACH_MARGIN
        )

    def blocked(self, obj: int, touched: set[int]) -> str:
        """Why a move toward ``obj`` stalled, from what the hand touched."""
        others = sorted(touched - {obj})
        top = self.sim.top(obj)
        fp = self.footprint(obj)
        for k in others:
            if self.sim.bottom(k) >= top - ON_TOP_SLACK and fp.contains(self.sim.position(k), 0.01):
                return f"blocked: {entity(k)} is on top"
        if others:
            return f"blocked: {entity(others[0])} is in the way"
        return f"blocked: the hand could not reach {entity(obj)}"

    # --- hand moves -----------------------------------------------------------------------

    def lift(self, height: float | None = None, held: int | None = None) -> None:
        """Straight up: to ``height``, or clear of everything (and a retreat at least)."""
        z = self.sim.hand()[2]
        goal = max(z + C.RETREAT_HEIGHT, self.transit_z(held)) if height is None else height
        here = self.hand.target[:3].copy()
        here[2] = max(goal, z)
        self.hand.move(here, speed=C.DESCEND_SPEED, stall_guard=False)

    def travel(self, xy: np.ndarray, yaw: float, held: int | None) -> None:
        """Up to a safe height, across, keeping that height."""
        z = max(self.transit_z(held), self.sim.hand()[2])
        here = self.hand.target[:3].copy()
        if here[2] < z - 1e-4:
            here[2] = z
            self.hand.move(here, stall_guard=False)
        self.hand.move([xy[0], xy[1], z], yaw=yaw, stall_guard=False)
