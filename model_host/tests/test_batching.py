import numpy as np
import pytest
import torch

from model_host import tokenizer as tok
from model_host.batching import PromptFormat, collate, encode_example, encode_prompt
from model_host.features import STATE_DIM
from model_host.model import TEXT_SLOT, EmbodiedLM, EmbodiedLMConfig
from tasks.tests.factory import obj, observation

OBS = observation(obj(1, "red"), obj(2, "blue", x=0.1), obj(3, "green", x=-0.1))
BODY = "Human: Stack <obj_1> on <obj_2>. Robot: nothing yet. I see <observation>."
PREFIX = "Obj 1 is <obj_1>. Obj 2 is <obj_2>. Obj 3 is <obj_3>."
CORPUS = [f"{PREFIX} {BODY}", "pick <obj_1>", "place <obj_1> on <obj_2>", "done"] * 10


@pytest.fixture(scope="module")
def tokenizer():
    return tok.train(CORPUS, vocab_size=300)


def test_every_entity_mention_and_the_observation_become_slots(tokenizer):
    e = encode_prompt(tokenizer, BODY, OBS)
    object_slots = [s for s in e.slots if s != TEXT_SLOT]
    # three referrals, the two named in the instruction, then the observation
    assert object_slots == [0, 1, 2, 0, 1, 0, 1, 2]
    assert tok.decode(tokenizer, e.ids).startswith(PREFIX)


def test_without_referrals_names_are_text_and_the_observation_is_bare(tokenizer):
    e = encode_prompt(tokenizer, BODY, OBS, PromptFormat(referrals=False))
    assert [s for s in e.slots if s != TEXT_SLOT] == [0, 1, 2]
    observation_id = tok.special_id(tokenizer, "<observation>")
    assert [i for i, s in zip(e.ids, e.slots, strict=True) if s != TEXT_SLOT] == [
        observation_id
    ] * 3
    assert "Obj 1 is" not in tok.decode(tokenizer, e.ids)


def test_a_vit_model_reads_the_frame_tokens_and_needs_a_frame(tokenizer):
    fmt = PromptFormat(state=False, image_tokens=4)
    with pytest.raises(ValueError, match="reads camera frames"):
        encode_prompt(tokenizer, BODY, OBS, fmt)
    frame = np.zeros((16, 16, 3), dtype=np.uint8)
    e = encode_prompt(tokenizer, BODY, OBS, fmt, frame)
    assert [s for s in e.slots if s != TEXT_SLOT] == [-2, -3, -4, -5]
    assert collate(tokenizer, [e]).images.shape == (1, 3, 16, 16)


def test_sparse_ids_map_to_rows_in_id_order(tokenizer):
    sparse = observation(obj(9, "red"), obj(4, "blue", x=0.1))
    e = encode_prompt(tokenizer, "Q: What colour is <obj_9>? A:", sparse)
    assert [s for s in e.slots if s != TEXT_SLOT] == [0, 1, 1]  # <obj_4> is row 0, <obj_9> row 1


def test_unknown_entity_is_refused(tokenizer):
    with pytest.raises(ValueError, match="names <obj_5> but the scene's objects are <obj_1>"):
        encode_prompt(tokenizer, "Q: What colour is <obj_5>? A:", OBS)


def test_targets_cover_the_answer_only_and_the_model_runs(tokenizer):
    a = encode_example(tokenizer, BODY, "pick <obj_1>", OBS)
    b = encode_example(tokenizer, "Q: What colour is <obj_1>? A:", "red", observation(obj(1)))
    batch = collate(tokenizer, [a, b])
    assert batch.states.shape == (2, 3, STATE_DIM) and batch.state_mask.sum() == 4
    learned = batch.targets[0][batch.loss_mask[0]].tolist()
    assert learned[-1] == tok.special_id(tokenizer, "<eos>")
    assert tok.decode(tokenizer, learned).strip() == "pick <obj_1>"
    config = EmbodiedLMConfig(vocab_size=tokenizer.get_vocab_size(), n_layer=1, n_embd=32,
                              n_head=2, state_dim=STATE_DIM, block_size=128)  # fmt: skip
    logits, loss = EmbodiedLM(config)(
        batch.idx, batch.slots, batch.states, batch.state_mask,
        targets=batch.targets, loss_mask=batch.loss_mask,
    )  # fmt: skip
    assert logits.shape[:2] == batch.idx.shape and torch.isfinite(loss)
