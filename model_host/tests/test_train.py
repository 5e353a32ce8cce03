"""`tabletalk train --config tiny` end to end: data, tokenizer, training, checkpoint, resume."""

import json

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
