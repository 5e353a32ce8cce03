"""The shipped understanding model (agents/understanding/checkpoint/) on the real encoder:
the issue's own sentences, read the way the issue asks, the BIO constraint of the decode,
thread safety, and a checkpoint that refuses labels it was not trained on. No training here.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import msgspec
import numpy as np
import pytest

from agents.understanding.model import ModelConfig, UnderstandingModel, bio_transitions, viterbi
from agents.understanding.tags import TAGS, words
from agents.understanding.understander import CHECKPOINT, Understander
from bus.request_messages import ObjectRef, Request


@pytest.fixture(scope="module")
def understander() -> Understander:
    return Understander()


def _is(ref: ObjectRef | None, **want: object) -> bool:
    return ref is not None and all(getattr(ref, k) == v for k, v in want.items())


def _stack_red_on_blue(r: Request) -> bool:
    (a,) = r.actions
    return (
        a.verb == "stack"
        and _is(a.subject, color="red")
        and a.target is not None
        and _is(a.target.object, color="blue")
    )


def _pick_then_onto_red_bar(r: Request) -> bool:
    first, last = r.actions[0], r.actions[-1]
    return (
        len(r.actions) == 2
        and first.verb == "pick"
        and _is(first.subject, color="black", shape="cylinder")
        and last.target is not None
        and _is(last.target.object, color="red", shape="bar")
    )


def _relation(kind: str, subject: dict, anchor: dict) -> Callable[[Request], bool]:
    def check(r: Request) -> bool:
        (a,) = r.actions
        rel = a.target.relation if a.target else None
        return (
            a.verb == "place"
            and _is(a.subject, **subject)
            and rel is not None
            and rel.kind == kind
            and _is(rel.anchor, **anchor)
        )

    return check


def _tower(r: Request) -> bool:
    (a,) = r.actions
    return a.verb == "tower" and _is(a.subject, every=True)


def _stack_then_region(r: Request) -> bool:
    return (
        len(r.actions) == 2
        and r.actions[0].verb == "stack"
        and _is(r.actions[0].subject, color="red", shape="cube")
        and r.actions[1].target is not None
        and r.actions[1].target.region == "top_right"
        and _is(r.actions[1].subject, color="green")
    )


def _question(kind: str, **about: object) -> Callable[[Request], bool]:
    def check(r: Request) -> bool:
        q = r.question
        return q is not None and q.kind == kind and (not about or _is(q.object, **about))

    return check


def _nothing(_r: Request) -> bool:
    return True


# (message, intent, what the rest must say): the issue's "Why" list, each a sentence today's
# rules got wrong
ISSUE = [
    ("I want the red block sitting on the blue block", "instruction", _stack_red_on_blue),
    ("stick the red one onto the blue one please", "instruction", _stack_red_on_blue),
    (
        "lift the black cylinder and set it down on the red bar",
        "instruction",
        _pick_then_onto_red_bar,
    ),
    (
        "put the blue triangle to the left of the red cylinder",
        "instruction",
        _relation("left_of", {"color": "blue", "shape": "triangle"}, {"color": "red"}),
    ),
    (
        "put the red cube next to the blue one",
        "instruction",
        _relation("next_to", {"color": "red", "shape": "cube"}, {"color": "blue"}),
    ),
    ("stack all the blocks into one tower", "instruction", _tower),
    (
        "put the red cube on the blue one and then move the green one to the top right",
        "instruction",
        _stack_then_region,
    ),
    ("now put it back where it was", "undo", _nothing),
    ("undo that", "undo", _nothing),
    ("what's on the table?", "question", _question("see")),
    ("how many things are on the table?", "question", _question("count")),
    ("which block is closest to me?", "question", _question("which")),
    ("is there a red block?", "question", _question("exists", color="red")),
    ("hey, what colour is the bar on the left?", "question", _question("color", shape="bar")),
]
# message -> how the shipped model misreads it (strict xfail); none since the checkpoint
# trained with the undo.back / undo.last families reads "now put it back where it was" as undo
MISREAD: dict[str, str] = {}


@pytest.mark.parametrize(
    ("text", "intent", "check"),
    [
        pytest.param(*case, marks=pytest.mark.xfail(strict=True, reason=MISREAD[case[0]]))
        if case[0] in MISREAD
        else case
        for case in ISSUE
    ],
    ids=[case[0] for case in ISSUE],
)
def test_reads_the_issues_sentences(understander, text, intent, check):
    request = understander.understand(text)
    shown = msgspec.json.encode(request).decode()
    assert request.by == "model" and 0.0 < request.confidence <= 1.0
    assert request.intent == intent, shown
    assert check(request), shown


def test_concurrent_reads_equal_sequential_ones(understander):
    texts = [case[0] for case in ISSUE]
    alone = [msgspec.json.encode(understander.understand(t)) for t in texts]
    with ThreadPoolExecutor(max_workers=4) as pool:
        together = list(pool.map(lambda t: msgspec.json.encode(understander.understand(t)), texts))
    assert together == alone


def test_an_empty_message_is_unknown(understander):
    request = understander.understand("   ")
    assert request.intent == "unknown" and request.actions == [] and request.question is None


def test_viterbi_never_continues_a_span_it_did_not_open():
    start, step = bio_transitions(TAGS)
    rng = np.random.default_rng(0)
    for _ in range(200):
        path = [TAGS[i] for i in viterbi(rng.normal(size=(9, len(TAGS))), start, step)]
        for before, tag in zip(["O", *path], path, strict=False):
            if tag.startswith("I-"):
                assert before in ("B-" + tag[2:], tag), path


def test_a_checkpoint_trained_on_other_tags_is_refused(tmp_path):
    folder = tmp_path / "checkpoint"
    shutil.copytree(CHECKPOINT, folder)
    config = json.loads((folder / "config.json").read_text())
    config["tags"] = config["tags"][:-2]
    (folder / "config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match="other tags"):
        UnderstandingModel.load(folder)


def test_a_tuned_top_starts_as_the_encoders_own_layers(understander):
    """The tuned path reads the frozen layer's wordpieces and runs its own copy of the layers
    above: copied, untrained, it must give exactly the frozen path's word states, padded
    batch included (so a tuned checkpoint differs from the encoder only by what it learned)."""
    encoder = understander.encoder
    model = UnderstandingModel(ModelConfig(layers=(4, 6), tune_top=2)).eval()
    for i, block in enumerate(model.top):
        block.copy_from(encoder.layers[4 + i])
    texts = [["put", "teh", "red", "blok", "on", "the", "blue", "one"], ["hi"], ["stack", "it"]]
    tuned = model.read_pieces(encoder.wordpiece_states(texts, 4))
    frozen = encoder.token_states(texts, (4, 6))
    for a, b in zip(tuned, frozen, strict=True):
        assert a.shape == b.shape and np.abs(a - b).max() < 1e-4


def test_a_tuned_top_must_read_the_layer_under_it():
    with pytest.raises(ValueError, match="tune_top 2"):
        ModelConfig(layers=(3, 6), tune_top=2)


def test_a_message_reads_the_same_alone_and_in_a_padded_batch():
    """Padding never leaks into a message's reading (the BiGRU runs packed in a batch)."""
    import torch

    from agents.understanding.model import pad

    torch.manual_seed(0)
    model = UnderstandingModel(ModelConfig(layers=(3,))).eval()
    rng = np.random.default_rng(0)
    messages = [rng.standard_normal((n, 384)).astype(np.float32) for n in (3, 9, 5)]
    with torch.inference_mode():
        batched = model(*pad(messages))
        for row, states in enumerate(messages):
            alone = model(*pad([states]))
            n = len(states)
            assert torch.allclose(alone[0][0], batched[0][row], atol=1e-5)
            assert torch.allclose(alone[2][0, :n], batched[2][row, :n], atol=1e-5)


@pytest.mark.parametrize(
    ("text", "intent"),
    [("eerase my profile", "forget"), ("sstop.", "cancel"), ("put it bback.", "undo")],
)
def test_typos_are_read_as_the_words_they_stand_for(understander, text, intent):
    request = understander.understand(text)
    assert request.intent == intent, msgspec.json.encode(request).decode()
    assert request.text == text  # the message itself is kept as typed


def test_the_shipped_vocabulary_is_what_its_command_writes(tmp_path):
    from agents.understanding import vocabulary

    counts = vocabulary.build()
    assert vocabulary.load(CHECKPOINT) == counts
    vocabulary.save(counts, tmp_path)
    assert vocabulary.load(tmp_path) == counts
    (tmp_path / vocabulary.VOCABULARY_FILE).write_text('{"red": 0}')
    with pytest.raises(ValueError, match="positive integers"):
        vocabulary.load(tmp_path)


def test_an_ensemble_averages_its_members_and_refuses_mixed_configs(understander, tmp_path):
    from agents.understanding.model import Ensemble

    first = understander.model.members[0]
    other = UnderstandingModel(first.config).eval()  # untrained: reads differently
    said = [["put", "the", "red", "block", "on", "the", "blue", "one"]]
    nothing = np.zeros((0, first.config.dim * len(first.config.layers)), np.float32)
    states = [*understander.encoder.token_states(said, first.config.layers), nothing]
    alone, torch_reading = Ensemble([first]).predict_inputs(states), first.predict(states)
    for served, read in zip(alone, torch_reading, strict=True):  # numpy's arithmetic: rounding
        assert (served.intent, served.question_kind, served.tags) == (
            read.intent, read.question_kind, read.tags,
        )  # fmt: skip
        assert served.intent_probability == pytest.approx(read.intent_probability, abs=1e-5)
    both = Ensemble([first, other]).predict_inputs(states)
    p, q = (m.probabilities(states)[0] for m in (first, other))
    best = int((p.intent + q.intent).argmax())
    assert both[0].intent == first.config.intents[best]
    assert both[0].intent_probability == pytest.approx(float((p.intent + q.intent)[best] / 2))
    assert both[1].intent == "unknown"  # nothing said, whoever reads it
    with pytest.raises(ValueError, match="another config"):
        Ensemble([first, UnderstandingModel(ModelConfig(layers=(4,))).eval()])
    shutil.copytree(CHECKPOINT, tmp_path / "ck")
    shipped = len(Ensemble.load(tmp_path / "ck").members)
    shutil.copy(tmp_path / "ck" / "model.safetensors", tmp_path / "ck" / "member-9.safetensors")
    assert len(Ensemble.load(tmp_path / "ck").members) == shipped + 1


def test_the_served_heads_compute_what_torch_computes(understander):
    """ServingHeads (numpy, every member at once) against each member's torch forward,
    averaged as predictions() averages them, on messages of one word to many."""
    from agents.understanding.model import ServingHeads

    members = understander.model.members
    said = [words(t) for t in (
        "stop", "what's on the table?", "put the red block on the blue one and then push "
        "the green cylinder a bit towards the bowl, without touching the yellow bar",
        "always put fruit in the basket", "gimme the duck",
    )]  # fmt: skip
    states = understander.encoder.token_states(said, members[0].config.layers)
    served = ServingHeads(members).probabilities(states)
    for i, message in enumerate(states):
        each = [m.probabilities([message])[0] for m in members]
        np.testing.assert_allclose(
            served[i].intent, np.mean([e.intent for e in each], 0), atol=1e-5
        )
        np.testing.assert_allclose(
            served[i].question_kind, np.mean([e.question_kind for e in each], 0), atol=1e-5
        )
        np.testing.assert_allclose(served[i].tags, np.mean([e.tags for e in each], 0), atol=1e-4)
