"""Wire messages of the assistant: what a person says, and the events of each turn.

A client publishes a :class:`ChatMessage` on ``tt/assistant/<user>/in`` and listens on
``tt/assistant/<user>/events``. Every event of one turn carries the message's
``message_id``; the last one has kind ``done`` and a :class:`TurnSummary`, which is what
``tabletalk ask --json`` prints.
"""

from __future__ import annotations

from typing import Literal

from bus.schema import Message
from bus.sim_messages import Observation

DEFAULT_ROBOT = "sim"

EventKind = Literal[
    "received",  # the assistant has the message (text: what it will do first)
    "reply",  # text for the person (markdown)
    "intent",  # text: the intent recognised
    "instruction",  # text: the instruction the model plans now; pending: the turn's later ones
    "plan",  # plan: the steps chosen so far (the last one runs next)
    "step_started",  # step
    "step_finished",  # step, ok, reason
    "scene",  # observation: the scene after a step or a disturbance
    "explanation",  # text: why, citing preferences
    "status",  # text: a service went down or came back; progress
    "error",  # text: what went wrong
    "done",  # summary: the turn is over
]
Awaiting = Literal["", "clarification", "confirmation"]


class ChatMessage(Message):
    """One thing the person said. ``message_id`` is chosen by the client and echoed on
    every event of the turn, so a client can tell its own turn's events apart."""

    SCHEMA = "tt.ChatMessage"

    text: str
    message_id: str
    robot: str = DEFAULT_ROBOT
    sent_at: float = 0.0  # unix seconds, by the client's clock (the assistant dates a turn
    # by its own clock on arrival)
    cancels: str = ""  # set: this message only cancels the turn with that id


class Citation(Message):
    """A preference a turn used, as the person said it."""

    SCHEMA = "tt.Citation"

    id: int
    text: str  # the person's own words
    source: str  # stated | correction | example | inferred
    said_at: float  # unix seconds


class ExecutedStep(Message):
    SCHEMA = "tt.ExecutedStep"

    step: str
    ok: bool
    reason: str = ""  # "" when ok; the sim's reason, or the model's failure detection


class TurnSummary(Message):
    """The outcome of one turn (``tabletalk ask --json``; documented in the README)."""

    SCHEMA = "tt.TurnSummary"

    user: str
    message_id: str
    reply: str
    intent: str
    instruction: str = ""  # the personalised instruction(s) the model planned, "; "-joined
    plan: list[str] = []  # every step the model chose, in order
    executed: list[ExecutedStep] = []
    success: bool | None = None  # judged on the physical state; None when nothing was asked
    preferences_used: list[Citation] = []
    scene: Observation | None = None  # the final observation (as `tabletalk sim state --json`)
    explanation: str = ""
    awaiting: Awaiting = ""  # the assistant asked a question and waits for the answer
    elapsed_s: float = 0.0
    understood_by: str = ""  # who read the message: "model", or "rules" (the fallback)


class AssistantEvent(Message):
    SCHEMA = "tt.AssistantEvent"

    user: str
    message_id: str
    seq: int  # 0, 1, 2 ... within the turn
    kind: EventKind
    at: float  # unix seconds, by the assistant's clock
    text: str = ""
    step: str = ""
    ok: bool | None = None
    reason: str = ""
    plan: list[str] = []
    pending: list[str] = []  # the parts of the turn not started yet, as the person reads them
    observation: Observation | None = None
    summary: TurnSummary | None = None
