"""The assistant's view of the other services: typed calls over the bus, each with a timeout.

A service that is not running raises :class:`bus.rpc.ServiceUnavailable`; one that refuses
a request raises :class:`bus.rpc.ServiceError`. The sim side is tasks.sim_client.
"""

from __future__ import annotations

import zenoh

from bus import keys
from bus.model_messages import AnswerReply, AnswerRequest, StepReply, StepRequest
from bus.profile_messages import (
    ApplyReply,
    ApplyRequest,
    Counts,
    Example,
    ExportRequest,
    ForgetRequest,
    GetRequest,
    InferReply,
    InferRequest,
    Operation,
    ProfileExport,
    ProfileView,
    RetrieveReply,
    RetrieveRequest,
    Scenario,
    SceneItem,
)
from bus.rpc import request
from bus.sim_messages import Observation

MODEL_TIMEOUT_S = 10.0
PROFILES_TIMEOUT_S = 10.0
PROFILES_APPLY_TIMEOUT_S = 20.0  # the first apply may load the text model's cache


class ModelClient:
    def __init__(self, session: zenoh.Session) -> None:
        self.session = session

    def step(self, instruction: str, obs: Observation, steps: list[str]) -> StepReply:
        message = StepRequest(instruction=instruction, observation=obs, steps=steps)
        return request(
            self.session,
            keys.model("step"),
            message,
            StepReply,
            service="model host",
            timeout_s=MODEL_TIMEOUT_S,
        )

    def answer(self, question: str, obs: Observation) -> str:
        message = AnswerRequest(question=question, observation=obs)
        return request(
            self.session,
            keys.model("answer"),
            message,
            AnswerReply,
            service="model host",
            timeout_s=MODEL_TIMEOUT_S,
        ).answer


class ProfilesClient:
    """One user's profile: every call goes to ``tt/profiles/<user>/…``."""

    def __init__(self, session: zenoh.Session, user: str) -> None:
        self.session = session
        self.user = user

    def _ask(self, operation: str, message, reply_type, timeout_s: float = PROFILES_TIMEOUT_S):
        return request(
            self.session,
            keys.profiles(self.user, operation),
            message,
            reply_type,
            service="profiles service",
            timeout_s=timeout_s,
        )

    def get(self) -> ProfileView:
        return self._ask("get", GetRequest(), ProfileView)

    def apply(
        self,
        text: str,
        message_id: str = "",
        said_at: float = 0.0,
        dry_run: bool = False,
        operations: list[Operation] | None = None,
        examples: list[Example] | None = None,
    ) -> ApplyReply:
        message = ApplyRequest(
            text=text,
            message_id=message_id,
            said_at=said_at,
            operations=operations,
            examples=examples or [],
            dry_run=dry_run,
        )
        return self._ask("apply", message, ApplyReply, PROFILES_APPLY_TIMEOUT_S)

    def retrieve(self, instruction: str, scene: list[SceneItem], limit: int) -> RetrieveReply:
        message = RetrieveRequest(instruction=instruction, scene=scene, limit=limit)
        return self._ask("retrieve", message, RetrieveReply)

    def infer(self, scenario: Scenario) -> list[list[str]]:
        reply = self._ask("infer", InferRequest(scenarios=[scenario], use_profile=True), InferReply)
        return reply.answers[0].placements

    def export(self) -> ProfileExport:
        return self._ask("export", ExportRequest(), ProfileExport)

    def forget(self) -> Counts:
        return self._ask("forget", ForgetRequest(), Counts)
