"""Wire messages of the model host: next step, open-loop plan, question answering.

Every request carries the observation the model should read (from the sim's ``obs``
publication or a ``state`` request), so the model host holds no world state of its own.
Entity tokens (``<obj_2>``) in instructions, steps and answers name objects by id.
"""

from __future__ import annotations

from typing import Literal

from bus.schema import Message
from bus.sim_messages import Observation

DEFAULT_PLAN_STEPS = 12  # a plan's step budget unless the request says otherwise
MAX_PLAN_STEPS = 64  # the most a plan request may ask for

PlanEnd = Literal["done", "budget", "context"]


class StepRequest(Message):
    """PaLM-E's planning loop: the instruction, the steps executed so far, the current
    observation → the next step (``pick <obj_2>``, ``place <obj_2> on <obj_4>``) or ``done``."""

    SCHEMA = "tt.StepRequest"

    instruction: str
    observation: Observation
    steps: list[str] = []


class StepReply(Message):
    SCHEMA = "tt.StepReply"

    step: str  # the next skill as text, or "done"
    done: bool  # step == "done"
    model: str  # checkpoint hash of the model that answered
    prompt_tokens: int = 0
    new_tokens: int = 0


class PlanRequest(Message):
    """Open loop: the model's own steps are fed back, the observation stays as given, until
    it says ``done`` or ``max_steps`` new steps are written."""

    SCHEMA = "tt.PlanRequest"

    instruction: str
    observation: Observation
    steps: list[str] = []  # steps already executed, before the plan starts
    max_steps: int = DEFAULT_PLAN_STEPS


class PlanReply(Message):
    SCHEMA = "tt.PlanReply"

    steps: list[str]  # the new steps, without the final "done"
    end: PlanEnd  # "done": the model finished; "budget": max_steps reached; "context": the
    # prompt outgrew the model's context
    model: str


class AnswerRequest(Message):
    """An embodied question (``What colour is <obj_3>?``) about the observation."""

    SCHEMA = "tt.AnswerRequest"

    question: str
    observation: Observation


class AnswerReply(Message):
    SCHEMA = "tt.AnswerReply"

    answer: str
    model: str
