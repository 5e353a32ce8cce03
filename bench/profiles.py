"""`tabletalk bench profiles`: retrieval latency at 10 / 1,000 / 100,000 preferences,
extraction latency and precision/recall on the labelled messages, and tidying accuracy on
held-out synthetic scenarios — each beside a baseline measured in the same run:

- retrieval: a full scan (every active preference read and scored, no term index);
- a write of one free-text preference (its embedding included): the same write of a
  placement, which has no embedding;
- extraction latency: one bare text-model encode of the message; precision/recall: the
  rules alone, without the text model;
- inference: each unseen object placed where its nearest seen example (by name) went.
"""

from __future__ import annotations

import random
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import msgspec

from bench import tidy_scenarios as synthetic
from bench.harness import Progress, Row, percentiles, ratio
from bench.profile_scoring import score_inference
from bus import vocab
from bus.preference_values import FreeText, Placement, Subject, Target
from bus.profile_messages import ApplyRequest, Operation, RetrieveRequest, SceneItem
from language.encoder import TextModel
from profiles.engine import ProfileEngine
from profiles.extraction_sets import (
    HELDOUT_WRITERS,
    heldout_messages,
    labelled_messages,
    score_extraction,
)
from profiles.retrieval import full_scan, retrieve
from profiles.understanding import Understanding

USER = "bench"
BASELINE_QUERIES = 20  # the full scan is slow at 100,000: fewer, still a p50
INSERT_BATCH = 5000
TOP_K = 10  # preferences asked for per retrieval
WRITES = 100  # single writes timed of each kind, after the largest size is filled


@dataclass(frozen=True)
class ProfilesBenchConfig:
    sizes: tuple[int, ...] = (10, 1000, 100000)  # preference counts to time retrieval at
    queries: int = 200  # retrievals per size to time
    scenarios: int = 200  # synthetic test scenarios for tidying

    def __post_init__(self) -> None:
        if not self.sizes or min(self.sizes) < 1:
            raise ValueError(f"bad sizes {self.sizes}: each at least 1")
        if self.queries < 1 or self.scenarios < 1:
            raise ValueError(
                f"bad queries {self.queries} or scenarios {self.scenarios}: each at least 1"
            )


class Latency(msgspec.Struct):
    p50_ms: float  # as served: term index + text-model re-ranking of free text
    p99_ms: float
    baseline_p50_ms: float
    baseline_p99_ms: float
    ratio_p50: float  # ours / baseline
    queries: int
    baseline_queries: int
    terms_only_p50_ms: float  # the index alone, no text model
    terms_only_p99_ms: float
    encode_p50_ms: float  # one bare encode of the same instructions: the text model's share
    encode_p99_ms: float


class HeldOut(msgspec.Struct):
    """Extraction on messages written apart from the rules (by writer: dev or test)."""

    messages: int
    writers: list[str]
    precision: float
    recall: float
    f1: float
    no_preference_correct: float
    baseline_precision: float  # rules alone
    baseline_recall: float


class Extraction(msgspec.Struct):
    """``messages`` .. ``baseline_recall``: on the set the rules were written against
    (profiles/data/extraction.jsonl); ``dev`` and ``test``: on the held-out writers."""

    messages: int
    precision: float
    recall: float
    f1: float
    kind_precision: float
    kind_recall: float
    no_preference_correct: float
    baseline_precision: float  # rules alone
    baseline_recall: float
    p50_ms: float
    p99_ms: float
    baseline_p50_ms: float  # one bare encode
    ratio_p50: float
    dev: HeldOut
    test: HeldOut


class Inference(msgspec.Struct):
    scenarios: int
    objects: int
    accuracy: float
    baseline_accuracy: float  # nearest seen example
    by_rule: dict[str, dict[str, float]]
    ms_per_scenario: float
    split: str = "test"


class Writes(msgspec.Struct):
    at: int  # preferences the person held
    writes: int
    p50_ms: float  # one free-text preference through the engine, its embedding included
    p99_ms: float
    baseline_p50_ms: float  # one placement (no embedding) through the engine
    baseline_p99_ms: float


class ProfilesBench(msgspec.Struct):
    retrieval: dict[str, Latency]
    writes: Writes
    write_p50_ms: float  # = writes.p50_ms, the figure at the top level
    extraction: Extraction
    inference: Inference
    model_load_s: float


class RulesOnly(Understanding):
    """The baseline extractor: the same rules, no text model decisions."""

    def states_preference(self, text: str) -> bool:
        return False

    def nearest_category(self, phrase: str) -> str | None:
        return None


def _synthetic_ops(n: int, rng: random.Random) -> list[Operation]:
    """n distinct active preferences: placements, favourites and free text on many objects."""
    ops = []
    for i in range(n):
        color = rng.choice(vocab.COLORS)
        obj = f"{rng.choice(vocab.OBJECTS)} {i}"
        kind = i % 3
        if kind == 0:
            region = rng.choice(vocab.REGIONS)
            value = Placement(subject=Subject(object=obj), target=Target(region=region))
            key, words = f"placement:object={obj}", f"the {obj} goes {region}"
            ops.append(Operation(op="add", kind="placement", key=key, value=value, words=words))
        elif kind == 1:
            place = rng.choice(vocab.RECEPTACLES)
            value = Placement(
                subject=Subject(color=color, shape=f"s{i}"), target=Target(receptacle=place)
            )
            key, words = f"placement:c{i}", f"{color} things go in the {place}"
            ops.append(Operation(op="add", kind="placement", key=key, value=value, words=words))
        else:
            text = f"I like my {obj} near the {rng.choice(vocab.RECEPTACLES)}"
            ops.append(Operation(op="add", kind="free_text", key=f"free_text:{i}",
                                 value=FreeText(text=text), words=text))  # fmt: skip
    return ops


def _queries(rng: random.Random, n: int) -> list[tuple[str, list[SceneItem]]]:
    out = []
    for _ in range(n):
        obj, color = rng.choice(vocab.OBJECTS), rng.choice(vocab.COLORS)
        scene = [SceneItem(name=rng.choice(vocab.OBJECTS)) for _ in range(4)]
        out.append((f"put the {color} {obj} away", scene))
    return out


def _retrieval(
    engine: ProfileEngine, sizes: tuple[int, ...], queries: int, progress: Progress
) -> dict[str, Latency]:
    rng = random.Random(0)
    out: dict[str, Latency] = {}
    done = 0
    all_ops = _synthetic_ops(max(sizes), rng)
    for size in sorted(sizes):
        progress(f"retrieval at {size:,} preferences ...")
        for start in range(done, size, INSERT_BATCH):  # free text embedded as it is written
            batch = all_ops[start : min(size, start + INSERT_BATCH)]
            engine.apply(USER, ApplyRequest(operations=batch))
            progress(f"  written {start + len(batch):,} of {size:,} (free text embedded)")
        done = size

        qs = _queries(rng, queries)
        engine.retrieve(USER, RetrieveRequest(instruction=qs[0][0], scene=qs[0][1]))  # warm
        ours, terms_only, encode = [], [], []
        for instruction, scene in qs:  # the instruction is encoded uncached: a real encode
            t0 = time.perf_counter()
            engine.retrieve(USER, RetrieveRequest(instruction=instruction, scene=scene))
            ours.append(1000 * (time.perf_counter() - t0))
            t0 = time.perf_counter()
            retrieve(engine.store, engine.index.of(USER), USER, instruction, scene, TOP_K)
            terms_only.append(1000 * (time.perf_counter() - t0))
            t0 = time.perf_counter()
            engine.model.encode([instruction], cache=False)
            encode.append(1000 * (time.perf_counter() - t0))
        base = []
        for instruction, scene in qs[: min(queries, BASELINE_QUERIES)]:
            t0 = time.perf_counter()
            full_scan(engine.store, USER, instruction, scene)[:TOP_K]
            base.append(1000 * (time.perf_counter() - t0))
        p50, p99 = percentiles(ours, 0.5, 0.99)
        b50, b99 = percentiles(base, 0.5, 0.99)
        t50, t99 = percentiles(terms_only, 0.5, 0.99)
        e50, e99 = percentiles(encode, 0.5, 0.99)
        out[str(size)] = Latency(
            p50, p99, b50, b99, ratio(p50, b50), len(ours), len(base), t50, t99, e50, e99
        )
    return out


def _writes(engine: ProfileEngine, at: int, progress: Progress) -> Writes:
    """One-preference writes into the filled profile, as a message's extraction makes them:
    free text (embedded at write time) against placements (no embedding)."""
    progress(f"{WRITES} writes of each kind at {at:,} preferences ...")
    rng = random.Random(1)
    ours, base = [], []
    for i in range(WRITES):
        obj, place = rng.choice(vocab.OBJECTS), rng.choice(vocab.RECEPTACLES)
        text = f"I would like my {obj} w{i} kept close to the {place}"
        free = Operation(op="add", kind="free_text", key=f"free_text:w{i}",
                         value=FreeText(text=text), words=text)  # fmt: skip
        placed = Placement(subject=Subject(object=f"{obj} w{i}"), target=Target(receptacle=place))
        placement = Operation(op="add", kind="placement", key=f"placement:w{i}", value=placed,
                              words=f"the {obj} w{i} goes in the {place}")  # fmt: skip
        t0 = time.perf_counter()
        engine.apply(USER, ApplyRequest(operations=[free]))
        ours.append(1000 * (time.perf_counter() - t0))
        t0 = time.perf_counter()
        engine.apply(USER, ApplyRequest(operations=[placement]))
        base.append(1000 * (time.perf_counter() - t0))
    p50, p99 = percentiles(ours, 0.5, 0.99)
    b50, b99 = percentiles(base, 0.5, 0.99)
    return Writes(at, WRITES, p50, p99, b50, b99)


def _extraction(model: TextModel, progress: Progress) -> Extraction:
    progress("extraction on the labelled messages ...")
    data = labelled_messages()
    understanding = Understanding(model)
    score = score_extraction(understanding.extract, data)
    baseline_rules = RulesOnly(model, learned=None)
    baseline = score_extraction(baseline_rules.extract, data)
    ours, bare = [], []
    for item in data:
        model.clear_cache()  # time real encodes, not cache hits
        t0 = time.perf_counter()
        understanding.extract(item.text)
        ours.append(1000 * (time.perf_counter() - t0))
        model.clear_cache()
        t0 = time.perf_counter()
        model.encode([item.text])
        bare.append(1000 * (time.perf_counter() - t0))
    p50, p99 = percentiles(ours, 0.5, 0.99)
    (b50,) = percentiles(bare, 0.5)
    held: dict[str, HeldOut] = {}
    for split in ("dev", "test"):
        progress(f"extraction on the held-out {split} writers ...")
        messages = heldout_messages(split)
        got, rules = (
            score_extraction(understanding.extract, messages),
            score_extraction(baseline_rules.extract, messages),
        )
        held[split] = HeldOut(
            messages=got.messages, writers=list(HELDOUT_WRITERS[split]),
            precision=got.precision, recall=got.recall, f1=got.f1,
            no_preference_correct=got.no_preference_correct,
            baseline_precision=rules.precision, baseline_recall=rules.recall,
        )  # fmt: skip
    return Extraction(
        messages=score.messages, precision=score.precision, recall=score.recall, f1=score.f1,
        kind_precision=score.kind_precision, kind_recall=score.kind_recall,
        no_preference_correct=score.no_preference_correct,
        baseline_precision=baseline.precision, baseline_recall=baseline.recall,
        p50_ms=p50, p99_ms=p99, baseline_p50_ms=b50, ratio_p50=ratio(p50, b50),
        dev=held["dev"], test=held["test"],
    )  # fmt: skip


def run(config: ProfilesBenchConfig, progress: Progress) -> ProfilesBench:
    n_scenarios = config.scenarios
    progress("loading all-MiniLM-L6-v2 ...")
    t0 = time.perf_counter()
    model = TextModel()
    load_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        engine = ProfileEngine(Path(tmp) / "bench.db", model)
        try:
            retrieval = _retrieval(engine, config.sizes, config.queries, progress)
            writes = _writes(engine, max(config.sizes), progress)
        finally:
            engine.close()
    extraction = _extraction(model, progress)
    progress(f"inference on {n_scenarios} held-out synthetic scenarios ...")
    from profiles.inference import TidyInference

    score = score_inference(TidyInference(model), synthetic.scenarios("test", n_scenarios))
    inference = Inference(
        scenarios=score.scenarios, objects=score.objects, accuracy=score.accuracy,
        baseline_accuracy=score.baseline_accuracy, by_rule=score.by_rule,
        ms_per_scenario=score.ms_per_scenario,
    )  # fmt: skip
    return ProfilesBench(retrieval, writes, writes.p50_ms, extraction, inference, load_s)


def rows(b: ProfilesBench) -> list[Row]:
    out = []
    for size, r in b.retrieval.items():
        out += [
            Row(f"retrieval p50 ms @ {size}", r.p50_ms, r.baseline_p50_ms, r.ratio_p50,
                "(baseline: full scan)"),
            Row(f"retrieval p99 ms @ {size}", r.p99_ms, r.baseline_p99_ms),
            Row(f"  terms only p50 / p99 ms @ {size}", r.terms_only_p50_ms, r.terms_only_p99_ms),
            Row(f"  one bare encode p50 / p99 ms @ {size}", r.encode_p50_ms, r.encode_p99_ms),
        ]  # fmt: skip
    w = b.writes
    out += [
        Row(f"write p50 ms @ {w.at}", w.p50_ms, w.baseline_p50_ms,
            ratio(w.p50_ms, w.baseline_p50_ms), "(free text, embedded; baseline: a placement)"),
        Row(f"write p99 ms @ {w.at}", w.p99_ms, w.baseline_p99_ms),
    ]  # fmt: skip
    e = b.extraction
    out += [
        Row("extraction p50 ms", e.p50_ms, e.baseline_p50_ms, e.ratio_p50,
            "(baseline: one bare encode)"),
        Row("extraction p99 ms", e.p99_ms),
        Row("extraction precision", e.precision, e.baseline_precision,
            note="(baseline: rules alone)", digits=3),
        Row("extraction recall", e.recall, e.baseline_recall, digits=3),
        Row("extraction messages", e.messages),
    ]  # fmt: skip
    for split, h in (("dev", e.dev), ("test", e.test)):
        out += [
            Row(f"  held-out {split} precision", h.precision, h.baseline_precision,
                note=f"({h.messages} messages, writers {', '.join(h.writers)})", digits=3),
            Row(f"  held-out {split} recall", h.recall, h.baseline_recall, digits=3),
        ]  # fmt: skip
    i = b.inference
    out.append(
        Row("inference accuracy (test split)", i.accuracy, i.baseline_accuracy,
            ratio(i.accuracy, i.baseline_accuracy), "(baseline: nearest seen example)", digits=3)
    )  # fmt: skip
    for rule, r in i.by_rule.items():
        out.append(Row(f"  rule {rule}", r["accuracy"], r["baseline"], digits=3))
    out.append(Row("inference ms per scenario", i.ms_per_scenario, digits=1))
    out.append(Row("model load s", b.model_load_s))
    return out
