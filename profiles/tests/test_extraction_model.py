"""The learned extraction: its generated data, its decoder, its checkpoint."""

from __future__ import annotations

from collections import Counter

import pytest

from bus.preference_values import Constraint, Favourite, MaxHeight, Placement, Subject, Target
from profiles.extraction_model import (
    CHECKPOINT,
    ExtractionConfig,
    ExtractionModel,
    _read,
    _target,
    decode,
    spans,
    spelled,
)
from profiles.statements import CLASSES, TAGS, generate, words
from profiles.understanding import _subject


def test_generation_is_seeded_and_every_statement_is_well_formed():
    one, again = generate(400, 7), generate(400, 7)
    assert [s.text for s in one] == [s.text for s in again]
    assert [s.text for s in one] != [s.text for s in generate(400, 8)]
    for s in one:
        assert len(s.words) == len(s.tags) and s.label in CLASSES
        assert all(tag in TAGS for tag in s.tags)
        if s.label == "none":
            assert set(s.tags) == {"O"}, s


def test_every_generated_label_decodes_to_its_operation():
    """The gold operations are the decoder's reading of the gold spans: a template whose
    spans the decoder cannot read would teach the model a label it can never output."""
    statements = generate(3000, 3)
    kinds = Counter()
    for s in statements:
        ops = decode(s.words, s.label, s.tags, s.text, _subject)
        if s.label == "none":
            assert ops == []
            continue
        assert len(ops) == 1, s
        op, _, _ = s.label.partition(":")
        assert ops[0].op == op, (s, ops)
        kinds[ops[0].kind] += 1
    assert set(kinds) >= {"placement", "constraint", "favourite", "name", "handedness",
                          "confirmation", "style", "free_text"}  # fmt: skip


def _tagged(text: str, roles: dict[str, str]) -> tuple[list[str], list[str]]:
    """``text``'s words with each phrase in ``roles`` tagged as its role."""
    ws = words(text)
    tags = ["O"] * len(ws)
    for phrase, role in roles.items():
        part = words(phrase)
        for i in range(len(ws) - len(part) + 1):
            if [w.lower() for w in ws[i : i + len(part)]] == part:
                tags[i : i + len(part)] = [f"B-{role}"] + [f"I-{role}"] * (len(part) - 1)
                break
        else:
            raise AssertionError(f"{phrase!r} not in {text!r}")
    return ws, tags


def test_decode_reads_the_value_that_stands():
    ws, tags = _tagged("I used to like blue but now it's green", {"green": "VAL"})
    (op,) = decode(ws, "supersede:favourite", tags, "…", _subject)
    assert op.op == "supersede" and op.value == Favourite(attribute="color", value="green")
    assert op.source == "correction"
    ws, tags = _tagged("pls keep teh reds top lft always", {"reds": "SUBJ", "top lft": "TGT"})
    (op,) = decode(ws, "add:placement", tags, "…", _subject)
    assert op.value == Placement(subject=Subject(color="red"), target=Target(region="top_left"))
    ws, tags = _tagged("no stackin more then 2 high ok", {"2": "NUM"})
    (op,) = decode(ws, "add:max_height", tags, "…", _subject)
    assert op.value == Constraint(rule=MaxHeight(levels=2))


def test_decode_gives_nothing_when_a_needed_span_is_missing_or_unreadable():
    ws, tags = _tagged("the fruit goes somewhere nice", {"fruit": "SUBJ"})
    assert decode(ws, "add:placement", tags, "…", _subject) == []  # no target
    ws, tags = _tagged("call me 42", {"42": "NAME"})
    assert decode(ws, "add:name", tags, "…", _subject) == []
    assert decode(["hi"], "none", ["O"], "hi", _subject) == []


def test_a_typo_is_read_as_the_word_one_letter_away_but_a_right_word_is_kept():
    assert spelled("top lft") == "top left"
    known = {"back", "the"}.__contains__  # as the encoder's tokenizer knows them
    assert spelled("the back edge") == "the black edge"
    assert _read(_target, "the back edge", known) == Target(region="top")  # not "black"
    assert _read(_target, "teh bowl", known) == Target(receptacle="bowl")
    assert spans(["a", "b", "c"], ["B-SUBJ", "I-SUBJ", "I-TGT"]) == {"SUBJ": "a b", "TGT": "c"}
    said = ["the", "porcelain", "cup", ",", "it", "was"]
    assert spans(said, ["O", "B-OBJ", "O", "O", "O", "O"]) == {"OBJ": "porcelain cup"}
    assert spans(["the", "red", ",", "ok"], ["O", "B-OBJ", "O", "O"]) == {"OBJ": "red"}


def test_the_shipped_checkpoint_loads_and_refuses_other_labels(tmp_path):
    model = ExtractionModel.load(CHECKPOINT)
    assert model.config.classes == CLASSES and model.config.tags == TAGS
    other = ExtractionModel(ExtractionConfig(classes=("none", "add:placement")))
    other.save(tmp_path)
    with pytest.raises(ValueError, match="retrain"):
        ExtractionModel.load(tmp_path)
