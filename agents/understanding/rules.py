"""Today's rules (agents.intents + agents.requests + agents.questions' patterns) read as a
bus Request: the understanding model's baseline in the bench, and the assistant's fallback
when the model is unsure of a message (agents.understanding.reader counts each use)."""

from __future__ import annotations

from agents import intents as rules_intents
from agents import questions as rules_questions
from agents.requests import Request as RulesRequest
from agents.understanding.lexicon import object_ref
from agents.understanding.tags import words
from bus.request_messages import Action, Clause, ObjectRef, Question, Request, Target

RULES_INTENT = {"maybe_preference": "preference", "empty": "unknown"}  # the rest are the same
RULES_VERB = {
    "stack": "stack", "place": "place", "put_in": "place", "grasp": "pick", "tidy": "tidy",
    "sort": "sort", "place_preferred": "place",
}  # fmt: skip


def _phrase(role: str, phrase: str) -> ObjectRef | None:
    return object_ref(role, words(phrase)) if phrase else None


def _rules_action(parsed: RulesRequest) -> Action:
    target = None
    if parsed.region:
        target = Target(region=parsed.region)
    elif parsed.target:
        target = Target(object=_phrase("DEST", parsed.target))
    return Action(
        verb=RULES_VERB[parsed.action],  # type: ignore[arg-type]
        subject=_phrase("SUBJ", parsed.subject),
        target=target,
    )


def _rules_question(text: str) -> Question:
    read = rules_questions.read_question(text)
    if read is None:
        return Question(kind="other")
    kind, phrase = read
    return Question(kind=kind, object=_phrase("QOBJ", phrase))  # type: ignore[arg-type]


def rules_request(text: str) -> Request:
    """Today's rules' reading of ``text`` as a Request, as well as their output allows: their
    intent (a "maybe preference" is a preference, an empty message unknown), their parsed
    instruction as one action, its clauses, and a question's kind from the question
    patterns (a question none of them matches is "other")."""
    understood = rules_intents.understand(text)
    intent = RULES_INTENT.get(understood.intent, understood.intent)
    parsed = understood.request
    actions, clauses = [], []
    if parsed is not None and intent in ("instruction", "preference", "correction"):
        actions = [_rules_action(parsed)]
        clauses = [
            Clause(kind=c.kind, object=_phrase("AVOID", c.object))  # type: ignore[arg-type]
            for c in parsed.clauses
        ]
    question = _rules_question(text) if intent == "question" else None
    return Request(
        text=text, intent=intent, actions=actions, clauses=clauses,  # type: ignore[arg-type]
        question=question, by="rules",
    )  # fmt: skip
