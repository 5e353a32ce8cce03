"""Talking to a `tabletalk sim` process over the bus, as the runner's SimClient."""

from __future__ import annotations

import time

import numpy as np
import zenoh

from bus import keys
from bus.rpc import ServiceError, request
from bus.schema import encode
from bus.sim_messages import (
    Disturbance,
    Frame,
    FrameRequest,
    Observation,
    ResetRequest,
    SkillRequest,
    SkillResult,
    StateRequest,
)
from sim_host.images import rgb_from_png
from tasks.runner import DisturbanceRefused, SceneRefused, SkillRefused

RESET_TIMEOUT_S = 30.0
SKILL_TIMEOUT_S = 60.0
STATE_TIMEOUT_S = 5.0
DISTURB_WAIT_S = 5.0


class BusSimClient:
    def __init__(self, session: zenoh.Session, robot: str) -> None:
        self.session = session
        self.robot = robot
        self.service = f"sim {robot}"

    def reset(self, req: ResetRequest) -> Observation:
        key = keys.sim(self.robot, "reset")
        try:
            return request(self.session, key, req, Observation, service=self.service,
                           timeout_s=RESET_TIMEOUT_S)  # fmt: skip
        except ServiceError as error:
            raise SceneRefused(error.reply.error) from None

    def skill(self, text: str) -> SkillResult:
        try:
            return request(
                self.session, keys.sim(self.robot, "skill"), SkillRequest(text=text), SkillResult,
                service=self.service, timeout_s=SKILL_TIMEOUT_S,
            )  # fmt: skip
        except ServiceError as error:
            raise SkillRefused(error.reply.error) from None

    def state(self) -> Observation:
        return request(self.session, keys.sim(self.robot, "state"), StateRequest(), Observation,
                       service=self.service, timeout_s=STATE_TIMEOUT_S)  # fmt: skip

    def frame(self, size: int) -> np.ndarray:
        """The top camera's current RGB frame, (size, size, 3) uint8."""
        reply = request(self.session, keys.sim(self.robot, "frame"), FrameRequest(size=size),
                        Frame, service=self.service, timeout_s=STATE_TIMEOUT_S)  # fmt: skip
        return rgb_from_png(reply.png)

    def disturb(self, disturbance: Disturbance) -> Observation:
        """Publish the disturbance and wait until the sim has applied it."""
        before = self.state().disturbances
        self.session.put(
            keys.sim(self.robot, "disturb"), encode(disturbance),
            encoding=zenoh.Encoding(disturbance.encoding()),
        )  # fmt: skip
        deadline = time.monotonic() + DISTURB_WAIT_S
        while time.monotonic() < deadline:
            obs = self.state()
            if obs.disturbances > before:
                return obs
            time.sleep(0.01)
        # the sim refuses a disturbance it cannot apply (no room there) by not applying it
        raise DisturbanceRefused(
            f"{self.service} did not apply the disturbance in {DISTURB_WAIT_S} s"
        )
