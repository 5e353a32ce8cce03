"""The extraction's labelled sets and how they are scored: the shipped set the rules were
written against (profiles/data/extraction.jsonl) and the held-out writers'
(extraction_heldout.jsonl), split by writer. The learned extraction chooses its epoch on the
dev writers; the test writers are never trained or tuned on."""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources

import msgspec

from bus.profile_messages import Operation
from profiles.understanding import signature

LABELLED_FILE = "extraction.jsonl"
HELDOUT_FILE = "extraction_heldout.jsonl"
TRAINING_FILE = "extraction_train.jsonl"
# fixed before any score on the file was seen: rules may be mended on dev, never on test
HELDOUT_WRITERS = {"dev": ("h1", "h3", "h5", "h7"), "test": ("h2", "h4", "h6", "h8")}
# written later, apart from the rules and from every held-out writer's lines: trained on
TRAIN_WRITERS: tuple[str, ...] = tuple(f"h{n}" for n in range(9, 21))


class Labelled(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A message and the operations it should yield, values typed. A free-text label's value
    is the message itself: only its op and kind are scored (``signature``)."""

    text: str
    ops: list[Operation]


class Written(Labelled, frozen=True, forbid_unknown_fields=True):
    """A held-out message, with who wrote it (each writer has their own phrasing habit)."""

    writer: str


def _read_lines(file: str, kind: type[Labelled]) -> list:
    """One message a line of profiles/data/``file``, decoded as ``kind``."""
    text = resources.files("profiles").joinpath("data", file).read_text()
    decoder = msgspec.json.Decoder(kind)
    return [decoder.decode(line) for line in text.splitlines() if line.strip()]


def labelled_messages() -> list[Labelled]:
    """The shipped labelled set (profiles/data/extraction.jsonl), one message a line: the
    set the rules were written against, so not a measure of generalisation."""
    return _read_lines(LABELLED_FILE, Labelled)


def heldout_messages(split: str) -> list[Written]:
    """The held-out messages of ``split`` (profiles/data/extraction_heldout.jsonl, written
    apart from the rules by eight writers of different habits; see HELDOUT_WRITERS)."""
    if split not in HELDOUT_WRITERS:
        raise ValueError(f"bad split {split!r}: use one of {', '.join(HELDOUT_WRITERS)}")
    items = _read_lines(HELDOUT_FILE, Written)
    return [item for item in items if item.writer in HELDOUT_WRITERS[split]]


def training_messages() -> list[Written]:
    """The training writers' messages (profiles/data/extraction_train.jsonl, TRAIN_WRITERS):
    people's phrasing the learned reader trains on beside the generated statements."""
    items = _read_lines(TRAINING_FILE, Written)
    strangers = {item.writer for item in items} - set(TRAIN_WRITERS)
    if strangers:
        raise ValueError(f"{TRAINING_FILE}: writers {sorted(strangers)} not in {TRAIN_WRITERS}")
    return items


@dataclass
class ExtractionScore:
    messages: int
    gold_ops: int
    predicted_ops: int
    precision: float
    recall: float
    f1: float
    kind_precision: float  # the kind alone right
    kind_recall: float
    no_preference_correct: float  # messages without a preference that yielded nothing
    mean_ms: float
    errors: list[dict] = field(default_factory=list)


def score_extraction(
    extract: Callable[[str], list[Operation]], data: list[Labelled]
) -> ExtractionScore:
    tp = tp_kind = gold_n = pred_n = 0
    none_total = none_ok = 0
    errors = []
    start = time.perf_counter()
    for item in data:
        predicted = extract(item.text)
        gold = Counter(signature(op) for op in item.ops)
        got = Counter(signature(op) for op in predicted)
        tp += sum((gold & got).values())
        gold_kinds = Counter((op.op, op.kind) for op in item.ops)
        got_kinds = Counter((op.op, op.kind) for op in predicted)
        tp_kind += sum((gold_kinds & got_kinds).values())
        gold_n += len(item.ops)
        pred_n += len(predicted)
        if not item.ops:
            none_total += 1
            none_ok += not predicted
        if gold != got:
            errors.append(
                {"text": item.text, "want": [list(s) for s in gold], "got": [list(s) for s in got]}
            )
    elapsed = time.perf_counter() - start
    precision = tp / pred_n if pred_n else 1.0
    recall = tp / gold_n if gold_n else 1.0
    return ExtractionScore(
        messages=len(data),
        gold_ops=gold_n,
        predicted_ops=pred_n,
        precision=precision,
        recall=recall,
        f1=2 * precision * recall / (precision + recall) if precision + recall else 0.0,
        kind_precision=tp_kind / pred_n if pred_n else 1.0,
        kind_recall=tp_kind / gold_n if gold_n else 1.0,
        no_preference_correct=none_ok / none_total if none_total else 1.0,
        mean_ms=1000 * elapsed / max(1, len(data)),
        errors=errors,
    )
