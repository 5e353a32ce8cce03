"""The client of a `tabletalk sim` process: reset, skill, state, frame, disturb.

Used by `tabletalk eval` (through the runner), the assistant, the CLI and the TUI alike. A
sim that is not running raises :class:`bus.rpc.ServiceUnavailable`; a request it refuses
raises one of the exceptions below, which the runner and the executor act on.
"""

from __future__ import annotations

import time

import numpy as np
import zenoh

from bus import keys
from bus.images import rgb_from_png
from bus.rpc import ServiceError, request
from bus.schema import M, Message, encode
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
from bus.timeouts import (
    SIM_DISTURB_WAIT_S,
    SIM_RESET_TIMEOUT_S,
    SIM_SKILL_TIMEOUT_S,
    SIM_STATE_TIMEOUT_S,
)

SIM_SERVICE = "simulator"  # errors name "simulator <robot>"
DISTURB_POLL_S = 0.01


class SceneRefused(Exception):
    """The sim could not build a sampled scene (e.g. no room): the draw is resampled."""


class DisturbanceRefused(Exception):
    """The sim could not apply a disturbance (e.g. no free room at the target)."""


class SkillRefused(Exception):
    """The sim refused a step (malformed, unknown object): the step fails, the episode goes on."""


class WorldChanged(Exception):
    """The table is not the one the step was meant for: the sim was reset or restarted."""


def sim_service(robot: str) -> str:
    """The name errors give the sim of ``robot``."""
    return f"{SIM_SERVICE} {robot}"


class SimClient:
    """One robot's simulator over the bus."""

    def __init__(self, session: zenoh.Session, robot: str) -> None:
        self.session = session
        self.robot = robot
        self.service = sim_service(robot)

    def _ask(self, leaf: str, message: Message, reply_type: type[M], timeout_s: float) -> M:
        return request(
            self.session, keys.sim(self.robot, leaf), message, reply_type,
            service=self.service, timeout_s=timeout_s,
        )  # fmt: skip

    def reset(self, req: ResetRequest) -> Observation:
        try:
            return self._ask("reset", req, Observation, SIM_RESET_TIMEOUT_S)
        except ServiceError as error:
            raise SceneRefused(error.reply.error) from None

    def skill(self, text: str, world: str = "") -> SkillResult:
        """Run one skill; with ``world``, only on that table (WorldChanged otherwise)."""
        request = SkillRequest(text=text, world=world)
        try:
            return self._ask("skill", request, SkillResult, SIM_SKILL_TIMEOUT_S)
        except ServiceError as error:
            if error.reply.field == "$.world":
                raise WorldChanged(error.reply.error) from None
            raise SkillRefused(error.reply.error) from None

    def state(self) -> Observation:
        return self._ask("state", StateRequest(), Observation, SIM_STATE_TIMEOUT_S)

    def frame(self, size: int) -> np.ndarray:
        """The top camera's current RGB frame, (size, size, 3) uint8."""
        reply = self._ask("frame", FrameRequest(size=size), Frame, SIM_STATE_TIMEOUT_S)
        return rgb_from_png(reply.png)

    def disturb(self, disturbance: Disturbance) -> Observation:
        """Publish the disturbance and wait until the sim has applied it."""
        before = self.state().disturbances
        self.session.put(
            keys.sim(self.robot, "disturb"), encode(disturbance),
            encoding=zenoh.Encoding(disturbance.encoding()),
        )  # fmt: skip
        deadline = time.monotonic() + SIM_DISTURB_WAIT_S
        while time.monotonic() < deadline:
            obs = self.state()
            if obs.disturbances > before:
                return obs
            time.sleep(DISTURB_POLL_S)
        # the sim refuses a disturbance it cannot apply (no room there) by not applying it
        raise DisturbanceRefused(
            f"{self.service} did not apply the disturbance in {SIM_DISTURB_WAIT_S:g} s"
        )
