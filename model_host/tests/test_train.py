"""`tabletalk train --config tiny` end to end: data, tokenizer, training, checkpoint, resume."""

import json
from dataclasses import replace

import pytest
from safetensors.torch import load_file

from model_host import train
from model_host.model import EmbodiedLM


def test_tiny_training_learns_checkpoints_and_resumes(tmp_path):
    first = train.main(train.config_named("tiny", steps=60), tmp_path, progress=lambda _: None)
    assert first["steps"] == 60
    history = [
        float(line.split(",")[1]) for line in (tmp_path / "loss.csv").read_text().split()[1:]
    ]
    assert sum(history[-10:]) / 10 < sum(history[:10]) / 10  # it learns
    assert (tmp_path / "loss.png").stat().st_size > 0
    resumed = train.main(
        train.config_named("tiny", steps=80), tmp_path, resume=True, progress=lambda _: None
    )
    assert resumed["steps"] == 80
    assert len((tmp_path / "loss.csv").read_text().split()) == 1 + 80
    config = json.loads((tmp_path / "config.json").read_text())
    model = EmbodiedLM.from_config(config["model"])
    model.load_state_dict(load_file(str(tmp_path / train.CHECKPOINT)))
    assert model.num_params() == resumed["params"]


def test_a_vit_encoder_trains_under_a_frozen_backbone_from_a_checkpoint(tmp_path):
    base = tmp_path / "state"
    train.main(train.config_named("tiny", steps=20), base, progress=lambda _: None)
    vit = tmp_path / "vit"
    train.main(
        train.config_named("tiny", steps=20, episodes_per_task=1, tasks=("q1", "p1")), vit,
        encoder="vit", init=base, freeze_backbone=True, rerun_path=tmp_path / "loss.rrd",
        progress=lambda _: None,
    )  # fmt: skip
    before, after = load_file(str(base / train.CHECKPOINT)), load_file(str(vit / train.CHECKPOINT))
    backbone = [k for k in before if k.startswith("transformer.")]
    assert backbone and all((before[k] == after[k]).all() for k in backbone)
    assert any(k.startswith("phi_vit.") for k in after)
    assert (tmp_path / "loss.rrd").stat().st_size > 0
    with pytest.raises(ValueError, match="needs --init"):
        train.main(train.config_named("tiny"), tmp_path / "x", freeze_backbone=True)


def test_task_weights_draw_a_family_more_often_and_are_checked(tmp_path):
    import random

    by_task = {"l1": [0, 1], "p1": [2, 3], "q1": [4, 5]}
    config = train.config_named("tiny", sampling="tasks", task_weights=(("l1", 6.0),))
    rng = random.Random(0)
    picks = [i for _ in range(100) for i in train._pick(config, by_task, 6, rng)]
    share = sum(i in by_task["l1"] for i in picks) / len(picks)
    assert 0.7 < share < 0.8  # 6 / (6 + 1 + 1)
    assert train.CONFIGS["default-l1x4"].sampling == "tasks"
    with pytest.raises(ValueError, match="not trained"):
        train.main(train.config_named("tiny", sampling="tasks", task_weights=(("zz", 2.0),)),
                   tmp_path)  # fmt: skip
    with pytest.raises(ValueError, match="need sampling"):
        train.main(train.config_named("tiny", task_weights=(("q1", 2.0),)), tmp_path)


def test_separate_pushes_a_pair_apart_once_and_survives_resume(tmp_path):
    import torch

    config = train.config_named("tiny", steps=10, separate=(("top", "bottom"),))
    train.main(config, tmp_path, progress=lambda _: None)
    state = torch.load(tmp_path / train.TRAIN_STATE, weights_only=False)
    assert state["separated"] == [("top", "bottom")]
    lines = []
    train.main(replace(config, steps=20), tmp_path, resume=True, progress=lines.append)
    assert not any(line.startswith("separated") for line in lines)  # not pushed apart again
    with pytest.raises(ValueError, match="not one token"):
        train.main(replace(config, separate=(("top", "xyzzyplugh"),)), tmp_path / "x")


def test_separate_moves_the_two_embeddings_apart():
    import torch

    from model_host import tokenizer as tok
    from model_host.model import EmbodiedLMConfig

    tokenizer = tok.train(["the top left", "the bottom right"] * 50, 300)
    model = EmbodiedLM(EmbodiedLMConfig(vocab_size=tokenizer.get_vocab_size(), block_size=32,
                                        n_layer=1, n_head=1, n_embd=16))  # fmt: skip
    a, b = (tokenizer.encode(w).ids[0] for w in (" top", " bottom"))
    weight = model.transformer.wte.weight
    with torch.no_grad():
        weight[b] = weight[a]
    train._separate(model, tokenizer, [("top", "bottom")], seed=0)
    cosine = torch.cosine_similarity(weight[a], weight[b], dim=0)
    assert cosine < 0.5
