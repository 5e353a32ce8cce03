"""Table points are bound like entities: the model reads and writes <point>, the host writes
the prompt's own digits back; a point the prompt never named is refused, never invented."""

import pytest
import torch

from model_host import tokenizer as tok
from model_host.batching import encode_example, encode_prompt
from model_host.points import POINT, hide_point, show_point
from model_host.train import _grown
from tasks.tests.factory import obj, observation

OBS = observation(obj(1, "red"), obj(2, "blue", x=0.1))
BODY = "Human: Put <obj_1> at [0.12, -0.05]. Robot: pick <obj_1>. I see <observation>."
CORPUS = ["Obj 1 is <obj_1>. " + BODY, "place <obj_1> at [0.30, 0.01]", "done"] * 10


def test_the_point_is_hidden_in_prompt_and_answer_and_written_back():
    tokenizer = tok.train(CORPUS, vocab_size=300)
    point_id = tokenizer.token_to_id(POINT)
    e = encode_example(tokenizer, BODY, "place <obj_1> at [0.12, -0.05]", OBS)
    assert e.point == "[0.12, -0.05]" and e.ids.count(point_id) == 2  # instruction, answer
    assert not any(tokenizer.id_to_token(i) in ("12", "-") for i in e.ids)
    assert show_point("place <obj_1> at <point>", e.point) == "place <obj_1> at [0.12, -0.05]"
    assert hide_point("pick <obj_1>") == ("pick <obj_1>", None)


def test_points_the_prompt_did_not_name_are_refused():
    tokenizer = tok.train(CORPUS, vocab_size=300)
    with pytest.raises(ValueError, match="not name"):
        encode_example(tokenizer, BODY, "place <obj_1> at [0.30, 0.01]", OBS)
    with pytest.raises(ValueError, match="one table point, not 2"):
        hide_point("Put <obj_1> at [0.1, 0.2] then at [0.3, 0.2].")
    with pytest.raises(ValueError, match="named none"):
        show_point("place <obj_1> at <point>", None)


def _from_before_points():
    """A tokenizer as checkpoints trained before <point> have: every special but it."""
    from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers

    old = Tokenizer(models.BPE())
    old.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    old.decoder = decoders.ByteLevel()
    specials = [t for t in tok.SPECIALS if t != POINT]
    trainer = trainers.BpeTrainer(vocab_size=300, special_tokens=specials, show_progress=False,
                                  initial_alphabet=pre_tokenizers.ByteLevel.alphabet())  # fmt: skip
    old.train_from_iterator(CORPUS, trainer=trainer)
    return old


def test_a_tokenizer_from_before_points_refuses_them_until_it_is_grown():
    old = _from_before_points()
    assert old.token_to_id(POINT) is None
    with pytest.raises(ValueError, match="has not learned to place at points"):
        encode_prompt(old, BODY, OBS)
    size = old.get_vocab_size()
    grown = tok.with_point(old)
    assert grown.get_vocab_size() == size + 1 and grown.token_to_id(POINT) == size
    assert encode_prompt(grown, BODY, OBS).point == "[0.12, -0.05]"


def test_a_grown_token_table_keeps_its_rows():
    saved, fresh = torch.ones(5, 3), torch.zeros(6, 3)
    grown = _grown(saved, fresh)
    assert grown is not None and grown.shape == (6, 3)
    assert grown[:5].eq(1).all() and grown[5].eq(0).all()
    assert _grown(torch.ones(5, 4), fresh) is None


def test_a_layer_reading_appended_features_keeps_its_columns_and_reads_them_as_zero():
    saved, fresh = torch.ones(4, 3), torch.randn(4, 5)
    grown = _grown(saved, fresh)
    assert grown is not None and grown.shape == (4, 5)
    assert grown[:, :3].eq(1).all() and grown[:, 3:].eq(0).all()
