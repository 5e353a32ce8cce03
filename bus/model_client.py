"""The client of the model host (`tabletalk model`): next step, whole plan, answer.

Used by the assistant, `tabletalk model step|plan|ask`, the benches and the e2e baseline. A
host that is not running raises :class:`bus.rpc.ServiceUnavailable`; one that refuses a
request raises :class:`bus.rpc.ServiceError`.
"""

from __future__ import annotations

import zenoh

from bus import keys
from bus.model_messages import (
    DEFAULT_PLAN_STEPS,
    AnswerReply,
    AnswerRequest,
    PlanReply,
    PlanRequest,
    StepReply,
    StepRequest,
)
from bus.rpc import request
from bus.schema import M, Message
from bus.sim_messages import Observation
from bus.timeouts import MODEL_PLAN_TIMEOUT_S, MODEL_TIMEOUT_S

MODEL_SERVICE = "model host"


class ModelClient:
    """The model host over the bus. ``timeout_s`` is for a step or an answer (a bench that
    loads the host passes ``bus.timeouts.MODEL_BENCH_TIMEOUT_S``); a plan waits longer."""

    def __init__(self, session: zenoh.Session, timeout_s: float = MODEL_TIMEOUT_S) -> None:
        self.session = session
        self.timeout_s = timeout_s

    def _ask(self, leaf: str, message: Message, reply_type: type[M], timeout_s: float) -> M:
        return request(
            self.session, keys.model(leaf), message, reply_type,
            service=MODEL_SERVICE, timeout_s=timeout_s,
        )  # fmt: skip

    def step(self, instruction: str, obs: Observation, steps: list[str]) -> StepReply:
        """PaLM-E's next step (or ``done``) for ``instruction`` after ``steps``."""
        message = StepRequest(instruction=instruction, observation=obs, steps=steps)
        return self._ask("step", message, StepReply, self.timeout_s)

    def plan(
        self,
        instruction: str,
        obs: Observation,
        steps: list[str],
        max_steps: int = DEFAULT_PLAN_STEPS,
    ) -> PlanReply:
        """Open loop: the model's own steps fed back against the unchanged ``obs``."""
        message = PlanRequest(
            instruction=instruction, observation=obs, steps=steps, max_steps=max_steps
        )
        return self._ask("plan", message, PlanReply, max(self.timeout_s, MODEL_PLAN_TIMEOUT_S))

    def answer_reply(self, question: str, obs: Observation) -> AnswerReply:
        """The whole reply (the answer and the checkpoint that gave it)."""
        message = AnswerRequest(question=question, observation=obs)
        return self._ask("answer", message, AnswerReply, self.timeout_s)

    def answer(self, question: str, obs: Observation) -> str:
        """An embodied question's answer, e.g. ``yes`` to "Was pick <obj_2> successful?"."""
        return self.answer_reply(question, obs).answer
