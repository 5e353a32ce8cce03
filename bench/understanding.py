"""`tabletalk bench understanding`: how well and how fast the shipped understanding model
reads a message, beside today's rules on the same messages.

- accuracy on generated messages of the TEST template families (held out from training and
  tuning) and on the people's utterances by the test writers (agents/understanding/data/
  people.jsonl, writers w3..w8; w1, w2, w9 and w10 are a dev split that may choose between models):
  intent accuracy, slot exact match, whole-request exact match, by intent
  (agents.understanding.evaluate says what each counts);
- the baseline: agents.intents + agents.requests (+ the question patterns), adapted to a
  Request, on the same messages;
- latency: ``Understander.understand`` one message at a time with the encoder loaded and
  warm (the assistant keeps it loaded), beside the rules on the same messages;
- fallback rate: the share of messages whose intent probability is under
  understander.FALLBACK_BELOW, where the rules would be asked too.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import msgspec

from agents.understanding.evaluate import (
    Gold,
    IntentScores,
    Scores,
    generated,
    model_readings,
    people,
    previous_verbs,
    rules_readings,
    score,
)
from agents.understanding.rules import rules_request
from agents.understanding.understander import FALLBACK_BELOW, Understander, encoder_inputs
from bench.harness import Progress, Row, percentiles, ratio

WARMUP = 10  # understand() calls before timing (first calls allocate)
READ_BATCH = 256  # messages per encoder call when scoring (timing is one at a time)


@dataclass(frozen=True)
class UnderstandingBenchConfig:
    messages: int = 2000  # generated test-family messages to score
    timed: int = 300  # messages timed one at a time through understand()

    def __post_init__(self) -> None:
        if self.messages < 1 or self.timed < 1:
            raise ValueError(f"bad messages {self.messages} or timed {self.timed}: at least 1")


class RulesBaseline(msgspec.Struct):
    n: int
    intent_accuracy: float
    slot_exact_match: float | None  # the rules write no tags: null
    request_exact_match: float
    request_exact_match_said: float
    by_intent: dict[str, IntentScores]
    people_split: Scores
    p50_ms: float
    p99_ms: float


class UnderstandingBench(msgspec.Struct):
    n: int  # generated test-family messages scored
    intent_accuracy: float
    slot_exact_match: float | None
    request_exact_match: float
    request_exact_match_said: float
    by_intent: dict[str, IntentScores]
    people_split: Scores
    baseline_rules: RulesBaseline
    p50_ms: float  # understand() per message, encoder loaded
    p99_ms: float
    encoder_p50_ms: float  # the encoder's word states alone, same messages
    timed: int
    fallback_rate: float  # generated test messages under the threshold
    people_fallback_rate: float
    fallback_threshold: float
    model_load_s: float


def _read(understander: Understander, golds: list[Gold]) -> tuple[Scores, float]:
    """Scores and fallback rate of the model on ``golds``, read in batches."""
    predictions = []
    for start in range(0, len(golds), READ_BATCH):
        predictions += understander.read([g.words for g in golds[start : start + READ_BATCH]])
    low = sum(p.intent_probability < FALLBACK_BELOW for p in predictions) / len(predictions)
    previous = previous_verbs(golds, understander.read)
    return score(golds, model_readings(golds, predictions, previous)), low


def _timed(golds: list[Gold], n: int) -> list[Gold]:
    """``n`` messages taken evenly from ``golds`` (repeating when there are fewer)."""
    step = len(golds) / n
    return [golds[int(i * step) % len(golds)] for i in range(n)]


def _ms(call, texts: list) -> list[float]:
    samples = []
    for text in texts:
        start = time.perf_counter()
        call(text)
        samples.append((time.perf_counter() - start) * 1000)
    return samples


def run(config: UnderstandingBenchConfig, progress: Progress) -> UnderstandingBench:
    started = time.perf_counter()
    understander = Understander()
    load_s = time.perf_counter() - started
    test = generated("test", config.messages)
    held_out = people()
    progress(f"model loaded in {load_s:.1f}s; scoring {len(test)} test, {len(held_out)} people")
    test_scores, fallback = _read(understander, test)
    people_scores, people_fallback = _read(understander, held_out)
    progress("scoring the rules on the same messages")
    rules_test = score(test, rules_readings(test))
    rules_people = score(held_out, rules_readings(held_out))

    timed = _timed(test + held_out, config.timed)
    texts = [g.text for g in timed]
    for text in texts[:WARMUP]:
        understander.understand(text)
    progress(f"timing {len(texts)} messages one at a time")
    model_ms = _ms(understander.understand, texts)
    encoder_ms = _ms(
        lambda ws: encoder_inputs(
            understander.encoder, understander.model.config, [ws], understander.speller
        ),
        [g.words for g in timed],
    )
    rules_ms = _ms(rules_request, texts)
    p50, p99 = percentiles(model_ms, 0.5, 0.99)
    rules_p50, rules_p99 = percentiles(rules_ms, 0.5, 0.99)
    return UnderstandingBench(
        **msgspec.structs.asdict(test_scores),
        people_split=people_scores,
        baseline_rules=RulesBaseline(
            **msgspec.structs.asdict(rules_test),
            people_split=rules_people,
            p50_ms=rules_p50,
            p99_ms=rules_p99,
        ),
        p50_ms=p50,
        p99_ms=p99,
        encoder_p50_ms=percentiles(encoder_ms, 0.5)[0],
        timed=len(texts),
        fallback_rate=fallback,
        people_fallback_rate=people_fallback,
        fallback_threshold=FALLBACK_BELOW,
        model_load_s=load_s,
    )


def _beside(label: str, value: float | None, baseline: float | None) -> Row:
    if value is None or baseline is None:
        shown = ("-" if value is None else value), ("-" if baseline is None else baseline)
        return Row(label, *shown, digits=3)
    return Row(label, value, baseline, ratio(value, baseline) if baseline else None, digits=3)


def rows(b: UnderstandingBench) -> list[Row | str]:
    r = b.baseline_rules
    out: list[Row | str] = [
        _beside(f"test intent accuracy (n {b.n})", b.intent_accuracy, r.intent_accuracy),
        _beside("test slot exact match", b.slot_exact_match, r.slot_exact_match),
        _beside("test request exact match", b.request_exact_match, r.request_exact_match),
        _beside(
            f"people intent accuracy (n {b.people_split.n})",
            b.people_split.intent_accuracy,
            r.people_split.intent_accuracy,
        ),
        _beside(
            "people request exact match",
            b.people_split.request_exact_match,
            r.people_split.request_exact_match,
        ),
        Row("understand p50 ms", b.p50_ms, r.p50_ms, ratio(b.p50_ms, r.p50_ms)),
        Row("understand p99 ms", b.p99_ms, r.p99_ms, ratio(b.p99_ms, r.p99_ms)),
        Row("encoder alone p50 ms", b.encoder_p50_ms),
        Row(f"fallback rate (p < {b.fallback_threshold})", b.fallback_rate, digits=3),
        Row("people fallback rate", b.people_fallback_rate, digits=3),
    ]
    out.append("by intent (test: model / rules request exact match, n):")
    for intent, s in b.by_intent.items():
        rules = r.by_intent.get(intent)
        shown = f"{rules.request_exact_match:.3f}" if rules else "-"
        out.append(f"  {intent:<12} {s.request_exact_match:.3f} / {shown}  ({s.n})")
    return out


HEADERS = ("model", "rules")
