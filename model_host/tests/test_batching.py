import pytest
import torch

from model_host import tokenizer as tok
from model_host.batching import collate, encode_example, encode_prompt
from model_host.features import STATE_DIM
from model_host.model import TEXT_SLOT, EmbodiedLM, EmbodiedLMConfig
from tasks.tests.factory import obj, observation

OBS = observation(obj(1, "red"), obj(2, "blue", x=0.1), obj(3, "green", x=-0.1))
PROMPT = (
    "Obj 1 is <obj_1>. Obj 2 is <obj_2>. Obj 3 is <obj_3>. Human: Stack <obj_1> on <obj_2>. "
    "Robot: nothing yet. I see <observation>."
)
CORPUS = [PROMPT, "pick <obj_1>", "place <obj_1> on <obj_2>", "done"] * 10


@pytest.fixture(scope="module")
def tokenizer():
    return tok.train(CORPUS, vocab_size=300)


def test_entity_referrals_and_observation_become_slots(tokenizer):
    e = encode_prompt(tokenizer, PROMPT, OBS)
    object_slots = [s for s in e.slots if s != TEXT_SLOT]
    assert object_slots == [0, 1, 2, 0, 1, 2]  # three referrals, then the observation
    entity_1 = tok.special_id(tokenizer, "<obj_1>")
    # after "Obj 1 is" and in the observation <obj_1> is a slot; in "Stack <obj_1>" it is text
    assert [s for i, s in zip(e.ids, e.slots, strict=True) if i == entity_1] == [0, TEXT_SLOT, 0]


def test_unknown_entity_is_refused(tokenizer):
    with pytest.raises(ValueError, match="names <obj_5> but the scene has 3 objects"):
        encode_prompt(tokenizer, "Obj 5 is <obj_5>.", OBS)


def test_targets_cover_the_answer_only_and_the_model_runs(tokenizer):
    a = encode_example(tokenizer, PROMPT, "pick <obj_1>", OBS)
    b = encode_example(tokenizer, "Obj 1 is <obj_1>. Q: What colour is <obj_1>? A:", "red",
                       observation(obj(1)))  # fmt: skip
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
