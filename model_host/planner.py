"""The model as a planner: the same interface as the oracle, answering and choosing each
next step by greedy decoding from the current observation."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import load_file

from bus.sim_messages import Observation
from model_host import tokenizer as tok
from model_host.batching import PromptFormat, encode_prompt, image_tensor, text_tensors
from model_host.datagen import qa_prompt
from model_host.model import EmbodiedLM
from model_host.points import show_point
from model_host.train import CHECKPOINT
from tasks.base import Episode, StepRecord, Task
from tasks.prompts import failure_question, planning_prompt

MAX_ANSWER_TOKENS = 40
DEFAULT_CHECKPOINT = Path(__file__).resolve().parent / "checkpoints" / "default"  # shipped


def weights_sha256(folder: str | Path) -> str:
    """The sha256 of a checkpoint folder's weights, hex: which model a number belongs to."""
    digest = hashlib.sha256()
    with (Path(folder) / CHECKPOINT).open("rb") as weights:
        for chunk in iter(lambda: weights.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


class LoadedModel:
    """A checkpoint folder (model.safetensors, config.json, tokenizer.json), ready to decode."""

    def __init__(self, folder: str | Path) -> None:
        folder = Path(folder)
        for name in (CHECKPOINT, "config.json", "tokenizer.json"):
            if not (folder / name).exists():
                raise FileNotFoundError(f"no {name} in checkpoint folder {folder}")
        config = json.loads((folder / "config.json").read_text())
        self.model = EmbodiedLM.from_config(config["model"])
        self.model.load_state_dict(load_file(str(folder / CHECKPOINT)))
        self.model.eval()
        self.tokenizer = tok.load(folder / "tokenizer.json")
        self.eos = tok.special_id(self.tokenizer, tok.EOS)
        # checkpoints from before the ablation option were all trained with referrals
        self.format = PromptFormat.of(self.model.config, config["train"].get("referrals", True))

    @property
    def needs_frames(self) -> bool:
        return self.format.image_tokens > 0

    @property
    def frame_size(self) -> int:
        return self.model.config.image_size

    @torch.no_grad()
    def complete(self, body: str, obs: Observation, frame: np.ndarray | None = None) -> str:
        """The model's answer to a prompt body (``Q: … A:`` or a planning-loop prompt);
        the entity referrals are added as the checkpoint was trained, and a ViT model reads
        ``frame`` (the top camera, frame_size pixels square). ValueError names a body or
        observation the model cannot read (model_host.batching.encode_prompt)."""
        e = encode_prompt(self.tokenizer, body, obs, self.format, frame)
        if len(e.ids) + MAX_ANSWER_TOKENS > self.model.config.block_size:
            return ""  # longer than the model can read: an empty (failing) answer, not a crash
        states = torch.from_numpy(e.states)[None]
        images = None if e.image is None else image_tensor([e.image])
        text_rows, text_states = text_tensors([e], len(e.ids))
        out = self.model.generate(
            torch.tensor([e.ids]), torch.tensor([e.slots]), states,
            torch.ones(states.shape[:2], dtype=torch.bool), images,
            max_new_tokens=MAX_ANSWER_TOKENS, stop_token=self.eos,
            text_rows=text_rows, text_states=text_states,
        )  # fmt: skip
        return show_point(tok.decode(self.tokenizer, out[0]).strip(), e.point)


class ModelPlanner:
    """``frames(size)`` gives the current camera frame, for a model with the ViT encoder."""

    name = "model"

    def __init__(
        self, model: LoadedModel, frames: Callable[[int], np.ndarray] | None = None
    ) -> None:
        if model.needs_frames and frames is None:
            raise ValueError("this checkpoint reads camera frames: give the planner a source")
        self.model = model
        self.frames = frames

    def _frame(self) -> np.ndarray | None:
        return (
            self.frames(self.model.frame_size) if self.frames and self.model.needs_frames else None
        )

    def answer(self, task: Task, episode: Episode, obs: Observation) -> str:
        return self._complete(qa_prompt(episode.question), obs)

    def next_step(
        self, task: Task, episode: Episode, obs: Observation, history: list[StepRecord]
    ) -> str:
        return self._complete(planning_prompt(episode.question, [r.step for r in history]), obs)

    def verify(self, step: str, obs: Observation) -> str:
        """Failure detection, as the fd family asks it: "Was pick <obj_j> successful?"."""
        return self._complete(qa_prompt(failure_question(step)), obs)

    def _complete(self, body: str, obs: Observation) -> str:
        """An unreadable prompt (the model's own earlier step named an object the scene does
        not have) is an empty answer, a failed step, not the end of the evaluation."""
        try:
            return self.model.complete(body, obs, self._frame())
        except ValueError:
            return ""
