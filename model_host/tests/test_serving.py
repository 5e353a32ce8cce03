"""model_host.serving with the shipped checkpoint: a batch answers exactly what
LoadedModel.complete answers one at a time, on real prompts and real sim scenes."""

from __future__ import annotations

import pytest

from model_host.planner import DEFAULT_CHECKPOINT, LoadedModel
from model_host.serving import answer_body, complete_batch, step_body
from sim_host.env import TabletopEnv


@pytest.fixture(scope="module")
def shipped() -> LoadedModel:
    return LoadedModel(DEFAULT_CHECKPOINT)


def test_shipped_checkpoint_batch_matches_complete(shipped: LoadedModel) -> None:
    """Real prompts on real sim scenes of 3 to 8 objects, in one mixed batch."""
    env = TabletopEnv("batch-test")
    items = []
    try:
        for n in (3, 5, 8):
            obs = env.reset(seed=n, n_objects=n)
            items += [
                (step_body("How to grasp <obj_2>?", []), obs),
                (step_body("How to stack <obj_1> on top of <obj_3>?", ["pick <obj_1>"]), obs),
                (answer_body("What colour is <obj_1>?"), obs),
                (answer_body("Is it possible to pick <obj_2> here?"), obs),
            ]
    finally:
        env.close()
    want = [shipped.complete(body, obs) for body, obs in items]
    got = complete_batch(shipped, items)
    assert [c.text for c in got] == want
    assert all(c.error == "" and c.new_tokens > 0 for c in got)
    # one request that cannot be read does not spoil the batch around it
    bad = [items[0], (step_body("How to grasp <obj_9>?", []), items[0][1]), items[2]]
    mixed = complete_batch(shipped, bad)
    assert [mixed[0].text, mixed[2].text] == [want[0], want[2]]
    assert "<obj_9>" in mixed[1].error and mixed[1].text == ""
