"""How well a reader understands: intent accuracy, slot exact match and whole-request exact
match, overall and by intent, for the learned model and, as the baseline, today's rules
(agents.intents + agents.requests + agents.questions' patterns, adapted to a Request).

- intent accuracy: the intent is the gold one;
- slot exact match: the tag sequence equals the gold one (only where both exist: the
  generated utterances read by the model; the people's utterances have no gold tags and the
  rules write none, so theirs is None);
- request exact match: the Request equals the gold one, ignoring ``confidence`` and ``by``
  (who read it, how sure) and every ``said`` (the words of each part as said: where a span
  begins is a labelling convention, "the red block" or "red block", not understanding);
  ``request_exact_match_said`` compares the ``said`` fields too.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import msgspec

from agents.understanding.generator import Split, generate
from agents.understanding.model import Prediction
from agents.understanding.people import TEST_WRITERS, by_writer, load_people
from agents.understanding.rules import rules_request
from agents.understanding.tags import words
from agents.understanding.understander import to_request
from bus.request_messages import Request

IGNORED = frozenset({"confidence", "by"})  # who read it and how sure: not what was asked
SAID = "said"
SPLIT_SEEDS: dict[str, int] = {"train": 0, "dev": 1, "test": 2}  # one generated set per split


@dataclass(frozen=True)
class Gold:
    """One labelled message: its words, its gold Request and, for a generated one, its gold
    tags."""

    text: str
    words: list[str]
    request: Request
    tags: list[str] | None = None
    context: str = ""  # the turn before, where the message leaves out its verb


@dataclass(frozen=True)
class Reading:
    """One reader's output for a message: its Request and the tags it wrote, if any."""

    request: Request
    tags: list[str] | None = None


class IntentScores(msgspec.Struct):
    n: int
    intent_accuracy: float
    slot_exact_match: float | None
    request_exact_match: float
    request_exact_match_said: float


class Scores(msgspec.Struct):
    n: int
    intent_accuracy: float
    slot_exact_match: float | None
    request_exact_match: float
    request_exact_match_said: float
    by_intent: dict[str, IntentScores]


def comparable(request: Request, keep_said: bool = False) -> Any:
    """The Request as plain data without what exact match ignores."""

    def strip(value: Any) -> Any:
        if isinstance(value, dict):
            return {
                k: strip(v)
                for k, v in value.items()
                if k not in IGNORED and (keep_said or k != SAID)
            }
        if isinstance(value, list):
            return [strip(v) for v in value]
        return value

    return strip(msgspec.to_builtins(request))


def same_request(a: Request, b: Request, keep_said: bool = False) -> bool:
    return comparable(a, keep_said) == comparable(b, keep_said)


def _rates(pairs: Sequence[tuple[Gold, Reading]]) -> tuple[int, float, float | None, float, float]:
    n = len(pairs)
    if n == 0:
        raise ValueError("no messages to score")
    intent = sum(g.request.intent == r.request.intent for g, r in pairs) / n
    tagged = [(g, r) for g, r in pairs if g.tags is not None and r.tags is not None]
    slots = sum(g.tags == r.tags for g, r in tagged) / len(tagged) if tagged else None
    request = sum(same_request(g.request, r.request) for g, r in pairs) / n
    said = sum(same_request(g.request, r.request, keep_said=True) for g, r in pairs) / n
    return n, intent, slots, request, said


def score(golds: Sequence[Gold], readings: Sequence[Reading]) -> Scores:
    """The scores of ``readings`` against ``golds`` (the same messages, in order)."""
    if len(golds) != len(readings):
        raise ValueError(f"{len(golds)} gold messages but {len(readings)} readings")
    for g, r in zip(golds, readings, strict=True):
        if g.text != r.request.text:
            raise ValueError(f"reading of {r.request.text!r} scored against {g.text!r}")
    pairs = list(zip(golds, readings, strict=True))
    by_intent: dict[str, list[tuple[Gold, Reading]]] = defaultdict(list)
    for g, r in pairs:
        by_intent[g.request.intent].append((g, r))
    return Scores(
        *_rates(pairs),
        by_intent={k: IntentScores(*_rates(v)) for k, v in sorted(by_intent.items())},
    )


def generated(split: Split, n: int) -> list[Gold]:
    """``n`` generated messages of ``split``'s template families, the same ones every run
    (training, its report and the bench read the same test messages)."""
    return [
        Gold(e.text, e.words, e.request, e.tags) for e in generate(n, SPLIT_SEEDS[split], split)
    ]


def people(writers: tuple[str, ...] = TEST_WRITERS) -> list[Gold]:
    """The people's utterances (data/people.jsonl) by ``writers``: by default the test
    writers, never trained or tuned on (DEV_WRITERS' may choose between models)."""
    return [
        Gold(e.text, words(e.text), e.request, context=e.context)
        for e in by_writer(load_people(), writers)
    ]


def previous_verbs(
    golds: Sequence[Gold], predict: Callable[[list[list[str]]], list[Prediction]]
) -> list[str | None]:
    """The verb of each message's context turn as ``predict`` reads it, what the assistant
    passes on from the turn before (None where there is no context or it asked nothing)."""
    with_context = [i for i, g in enumerate(golds) if g.context]
    said = [words(golds[i].context) for i in with_context]
    out: list[str | None] = [None] * len(golds)
    for i, ws, p in zip(with_context, said, predict(said) if said else [], strict=True):
        actions = to_request(golds[i].context, ws, p).actions
        out[i] = actions[0].verb if actions else None
    return out


def model_readings(
    golds: Sequence[Gold], predictions: Sequence[Prediction],
    previous: Sequence[str | None] | None = None,
) -> list[Reading]:  # fmt: skip
    """The model's predictions on ``golds`` decoded into Requests, each with the previous
    turn's verb where ``previous`` gives one (see previous_verbs)."""
    previous = previous if previous is not None else [None] * len(golds)
    return [
        Reading(to_request(g.text, g.words, p, verb), p.tags)
        for g, p, verb in zip(golds, predictions, previous, strict=True)
    ]


def rules_readings(golds: Sequence[Gold]) -> list[Reading]:
    return [Reading(rules_request(g.text)) for g in golds]
