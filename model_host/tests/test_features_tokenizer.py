import math

import numpy as np
import pytest

from model_host import tokenizer as tok
from model_host.features import STATE_DIM, state_matrix
from tasks.tests.factory import obj, observation

CORPUS = [
    "Obj 1 is <obj_1>. Obj 2 is <obj_2>. What colour is <obj_2>?",
    "Human: Stack <obj_1> on <obj_2>. Robot: pick <obj_1>. I see <observation>.",
    "place <obj_1> on <obj_2>",
    "The red object is in the center of the table.",
] * 20


def test_state_matrix_rows_follow_ids_and_encode_the_hand():
    obs = observation(obj(2, "blue", x=0.2), obj(1, "red", x=-0.2, held=True))
    m = state_matrix(obs)
    assert m.shape == (2, STATE_DIM) and m.dtype == np.float32
    assert m[0, 0] == pytest.approx(-0.5) and m[0, 9] == 1.0  # row 0 is <obj_1>, held
    assert m[1, 11] == 1.0  # <obj_2> sees the hand busy


def test_a_block_with_another_on_it_says_so_and_the_top_one_does_not():
    # p2's cover sits on the target; in p3 the target sits on another: only this column
    # tells the two apart from the target's own row (resting_on is set for the top block)
    obs = observation(obj(1, "red"), obj(2, "blue", z=0.06, on=1), obj(3, "green", x=0.2))
    covered = state_matrix(obs)[:, -1]
    assert covered.tolist() == [1.0, 0.0, 0.0]


def test_state_matrix_refuses_bad_scenes():
    with pytest.raises(ValueError, match="1 to 16 objects, got 0"):
        state_matrix(observation())
    with pytest.raises(ValueError, match="non-finite"):
        state_matrix(observation(obj(1, x=math.nan)))


def test_tokenizer_keeps_entities_atomic_and_round_trips_anything(tmp_path):
    t = tok.train(CORPUS, vocab_size=300)
    ids = t.encode("pick <obj_12> then <obj_3>").ids
    assert tok.special_id(t, "<obj_12>") in ids and tok.special_id(t, "<obj_3>") in ids
    odd = "Zebra-ñandú 🦓 on the spaceship?!"
    assert t.decode(t.encode(odd).ids) == odd
    path = tmp_path / "tokenizer.json"
    t.save(str(path))
    assert tok.load(path).encode("place <obj_1>").ids == t.encode("place <obj_1>").ids
