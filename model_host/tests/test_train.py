"""`tabletalk train --config tiny` end to end: data, tokenizer, training, checkpoint, resume."""

import json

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
