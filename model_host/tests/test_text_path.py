"""The pretrained text path: the instruction's words carry MiniLM's states, entity words keep
their token and φ_state, and a model with the path trains and decodes on them."""

import numpy as np
import pytest
import torch

from model_host import text_path
from model_host import tokenizer as tok
from model_host.batching import (
    PromptFormat,
    collate,
    encode_example,
    encode_prompt,
    text_tensors,
)
from model_host.features import STATE_DIM
from model_host.model import NO_TEXT, TEXT_SLOT, EmbodiedLM, EmbodiedLMConfig
from tasks.tests.factory import obj, observation

OBS = observation(obj(1, "red"), obj(2, "blue", x=0.1), obj(3, "green", x=-0.1))
BODY = "Human: Stack <obj_1> on <obj_2>. Robot: nothing yet. I see <observation>."
TEXT = PromptFormat(text=True)
CORPUS = ["Obj 1 is <obj_1>. " + BODY, "pick <obj_1>", "place <obj_1> on <obj_2>", "done"] * 10


@pytest.fixture(scope="module")
def tokenizer():
    return tok.train(CORPUS, vocab_size=300)


def test_the_instruction_is_cut_out_of_both_prompt_formats():
    cut = text_path.split_body(BODY)
    assert cut is not None and cut.instruction == "Stack <obj_1> on <obj_2>."
    assert cut.before + cut.instruction + cut.after == BODY
    question = text_path.split_body("Q: What colour is <obj_3>? A:")
    assert question is not None and question.instruction == "What colour is <obj_3>?"
    assert text_path.split_body("pick <obj_1>") is None
    assert text_path.words("Put <obj_2> at <point>, please.") == [
        "Put", "<obj_2>", "at", "<point>", ",", "please", ".",
    ]  # fmt: skip


def test_each_word_is_one_position_and_entities_keep_their_token_and_state(tokenizer):
    e = encode_prompt(tokenizer, BODY, OBS, TEXT)
    rows = [(i, s, r) for i, s, r in zip(e.ids, e.slots, e.text_rows, strict=True) if r >= 0]
    assert [r for _, _, r in rows] == [0, 1, 2, 3, 4]  # Stack <obj_1> on <obj_2> .
    entity = {tok.special_id(tokenizer, "<obj_1>"): 0, tok.special_id(tokenizer, "<obj_2>"): 1}
    assert [(entity.get(i), s) for i, s, _ in rows if s != TEXT_SLOT] == [(0, 0), (1, 1)]
    assert e.text_states is not None and e.text_states.shape == (5, text_path.TEXT_DIM)
    # the BPE text keeps no trace of the instruction: "Stack" is not tokenized anywhere
    assert "Stack" not in tok.decode(tokenizer, e.ids)
    # renaming the objects reads the same words: the encoder sees "object" for either
    again = encode_prompt(tokenizer, BODY.replace("<obj_1>", "<obj_3>"), OBS, TEXT)
    assert np.array_equal(again.text_states, e.text_states)
    # without the path nothing changes
    plain = encode_prompt(tokenizer, BODY, OBS)
    assert plain.text_states is None and set(plain.text_rows) == {NO_TEXT}


def test_with_object_names_each_referral_carries_its_objects_name(tokenizer):
    """The referral "Obj j is <obj_j>"... position of each object also reads the encoder's
    state of its name, rows first in text_states; the instruction's rows come after."""
    named = encode_prompt(tokenizer, BODY, OBS, PromptFormat(text=True, names=True))
    plain = encode_prompt(tokenizer, BODY, OBS, TEXT)
    names = text_path.name_states([o.name for o in OBS.objects])
    assert named.text_states is not None and len(named.text_states) == 3 + 5
    assert np.array_equal(named.text_states[:3], names)
    assert np.array_equal(named.text_states[3:], plain.text_states)
    referral = [(s, r) for s, r in zip(named.slots, named.text_rows, strict=True)
                if s >= 0 and r < 3 and r != NO_TEXT]  # fmt: skip
    assert referral == [(0, 0), (1, 1), (2, 2)]  # object row j carries name row j
    instruction = [r for r in named.text_rows if r >= 3]
    assert instruction == [r + 3 for r in plain.text_rows if r >= 0]
    # names that differ in colour read differently; the same name reads the same
    red, blue, red_again = text_path.name_states(["small red cube", "small blue cube",
                                                  "small red cube"])  # fmt: skip
    assert np.array_equal(red, red_again) and not np.allclose(red, blue)


def test_a_paraphrase_lands_nearer_its_family_than_another_familys():
    def mean(said: str) -> np.ndarray:
        return text_path.word_states(text_path.words(said)).mean(0)

    grasp, held_out, stack = (mean(s) for s in (
        "Grasp <obj_1>.", "Could you pick up <obj_1> for me?", "Stack <obj_1> on <obj_2>.",
    ))  # fmt: skip

    def cosine(a: np.ndarray, b: np.ndarray) -> float:
        return float(a @ b / np.linalg.norm(a) / np.linalg.norm(b))

    assert cosine(held_out, grasp) > cosine(held_out, stack)


def test_a_text_path_model_learns_and_decodes_what_it_was_taught(tokenizer):
    torch.manual_seed(0)
    config = EmbodiedLMConfig(vocab_size=tokenizer.get_vocab_size(), block_size=96,
                              n_layer=1, n_head=2, n_embd=32, state_dim=STATE_DIM,
                              text_dim=text_path.TEXT_DIM)  # fmt: skip
    model = EmbodiedLM(config)
    pairs = [("Human: Grasp <obj_1>. Robot: nothing yet. I see <observation>.", "pick <obj_1>"),
             ("Human: Stack <obj_1> on <obj_2>. Robot: nothing yet. I see <observation>.",
              "pick <obj_1>, place <obj_1> on <obj_2>")]  # fmt: skip
    batch = collate(tokenizer, [encode_example(tokenizer, b, a, OBS, TEXT) for b, a in pairs])
    assert batch.text_rows is not None and batch.text_states is not None
    optimizer = torch.optim.AdamW(model.parameters(), lr=3e-3)
    for _ in range(150):
        _, loss = model(batch.idx, batch.slots, batch.states, batch.state_mask,
                        targets=batch.targets, loss_mask=batch.loss_mask,
                        text_rows=batch.text_rows, text_states=batch.text_states)  # fmt: skip
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    # the two prompts differ only in their instructions' words: the answers tell them apart
    for body, answer in pairs:
        e = encode_prompt(tokenizer, body, OBS, TEXT)
        rows, states = text_tensors([e], len(e.ids))
        out = model.generate(torch.tensor([e.ids]), torch.tensor([e.slots]),
                             torch.from_numpy(e.states)[None], max_new_tokens=16,
                             stop_token=tok.special_id(tokenizer, tok.EOS),
                             text_rows=rows, text_states=states)  # fmt: skip
        assert tok.decode(tokenizer, out[0]).strip() == answer
