"""Explanations: every plan says why, citing the preference it followed and when it was said;
"why did you do that?" is answered from the episode's record."""

from __future__ import annotations

from agents.compose import UNDO_MOVED_M, Composition, moved_by
from agents.executor import EpisodeRecord
from agents.grounding import listed
from agents.preferences import cite, when_said
from bus.preference_values import (
    Careful,
    Confirmation,
    Constraint,
    Favourite,
    FreeText,
    Handedness,
    KeepClear,
    MaxHeight,
    Name,
    NoStackOn,
    NoTouch,
    Placement,
    Style,
    Subject,
)
from bus.profile_messages import Operation, Preference
from tasks import world_view as W
from tasks.episode import BUDGET, CANCELLED

STOP_REASONS = {
    BUDGET: "I ran out of steps",
    CANCELLED: "you asked me to stop",
}


def _because(prefs: list[Preference]) -> str:
    if not prefs:
        return "as you asked"
    return "because " + " and ".join(cite(p) for p in prefs)


def intent_text(c: Composition) -> str:
    """What the assistant is about to do and why: one sentence per sub-task."""
    parts = [f"I'll {t.summary}, {_because(t.because)}." for t in c.subtasks]
    return " ".join([*parts, *c.notes])


def outcome(c: Composition, record: EpisodeRecord) -> str:
    lines = []
    for i, task in enumerate(c.subtasks):
        done = record.achieved[i] if i < len(record.achieved) else None
        state = "Done" if done else "Not done" if done is False else "Not started"
        unmet = record.unmet[i] if done is False and i < len(record.unmet) else ""
        seen = f" (on the table: {unmet})" if unmet else ""
        lines.append(f"{state}: {task.summary}, {_because(task.because)}{seen}.")
    failed = [s for s in record.executed if not s.ok]
    if failed:
        lines.append(
            f"{len(failed)} of {len(record.executed)} steps failed "
            f"({'; '.join(f'{s.step}: {s.reason}' for s in failed[:3])}), and I "
            "re-planned from what I saw."
        )
    also = _moved_unasked(c, record)
    if also:
        lines.append(f"I also moved {listed(also)} on the way.")
    if record.replans:
        lines.append(f"I started over {record.replans} time(s) from the current scene.")
    if record.stopped:
        lines.append(f"I stopped because {STOP_REASONS.get(record.stopped, record.stopped)}.")
    return " ".join([*lines, *c.notes])


def _moved_unasked(c: Composition, record: EpisodeRecord) -> list:
    """What ended up elsewhere though no sub-task asked to move it (cleared out of the way,
    or knocked): said, never hidden."""
    asked = moved_by(c.subtasks)
    start = {o.id: o for o in record.initial.objects}
    return [
        o for o in record.final.objects
        if o.id in start and o.id not in asked
        and W.distance_xy(o.position, start[o.id].position) > UNDO_MOVED_M
    ]  # fmt: skip


def reply(c: Composition, record: EpisodeRecord, verbosity: str) -> str:
    """The turn's answer, as brief or detailed as the person likes."""
    if record.success:
        head = "Done."
    elif record.stopped == CANCELLED:
        head = "Stopped."
    else:
        head = "I couldn't finish that."
    if verbosity == "brief":
        return head
    body = outcome(c, record)
    text = body if record.success else f"{head} {body}"
    if verbosity == "detailed":
        steps = "\n".join(
            f"{i + 1}. {s.step}: {'ok' if s.ok else s.reason}"
            for i, s in enumerate(record.executed)
        )
        return f"{text}\n\nSteps:\n{steps}" if steps else text
    return text


def why(c: Composition, record: EpisodeRecord) -> str:
    steps = ", ".join(s.step for s in record.executed) or "no steps"
    return (
        f"You asked me to {' and '.join(t.summary for t in c.subtasks)}. I planned it step "
        f"by step from what I saw: {steps}. {outcome(c, record)}"
    )


def _operation_text(op: Operation) -> str:
    """What was understood, said from the typed value (so a misreading shows: "be careful
    with the porcelain" is visibly not the cup); a removal or free text by its words."""
    value = op.value
    if op.op == "remove" or value is None or isinstance(value, FreeText):
        return op.words or op.kind
    if isinstance(value, Placement):
        where = value.target.place().replace("_", " ")
        return f"{_subject_text(value.subject)} go in the {where}"
    if isinstance(value, Constraint):
        rule = value.rule
        if isinstance(rule, MaxHeight):
            return f"never stack more than {rule.levels} high"
        if isinstance(rule, KeepClear):
            return f"keep the {rule.region.replace('_', ' ')} clear"
        verb = {NoTouch: "never touch", Careful: "be careful with",
                NoStackOn: "never put anything on"}[type(rule)]  # fmt: skip
        return f"{verb} the {rule.object}"
    if isinstance(value, Favourite):
        if value.object is not None:
            return f"your favourite is the {value.object}"
        return f"your favourite {value.attribute} is {value.value}"
    if isinstance(value, Name):
        return f"I'll call you {value.name}"
    if isinstance(value, Handedness):
        return f"you're {value.hand}-handed"
    if isinstance(value, Confirmation):
        return "ask before I move things" if value.policy == "always" else "go ahead without asking"
    if isinstance(value, Style):
        return f"{value.verbosity} answers" if value.verbosity else f"a {value.tone} tone"
    return op.words or op.kind


def _subject_text(subject: Subject) -> str:
    """Subject(color="red") → "red things"; Subject(object="apple") → "the apple"."""
    if subject.object is not None:
        return f"the {subject.object}"
    if subject.category is not None:
        return subject.category
    words = [w for w in (subject.color, subject.shape) if w is not None]
    noun = "s" if subject.shape is not None else " things"
    return " ".join(words) + noun


def noted(ops: list[Operation]) -> str:
    if not ops:
        return "I didn't find anything to remember in that."
    said = "; ".join(
        ("I'll forget that " if op.op == "remove" else "") + _operation_text(op) for op in ops
    )
    kept = any(op.op != "remove" for op in ops)
    return f"Got it: {said}." + (" I'll remember that." if kept else "")


def profile_text(prefs: list[Preference]) -> str:
    if not prefs:
        return "I don't know anything about you yet. Tell me what you like!"
    lines = [f"- {p.words} ({p.kind}, {p.source} {when_said(p)})" for p in prefs]
    return "Here's what I know about you:\n" + "\n".join(lines)
