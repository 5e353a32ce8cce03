"""The model as a planner: the same interface as the oracle, answering and choosing each
next step by greedy decoding from the current observation."""

from __future__ import annotations

import json
from pathlib import Path

import torch
from safetensors.torch import load_file

from bus.sim_messages import Observation
from model_host import tokenizer as tok
from model_host.batching import encode_prompt
from model_host.datagen import qa_prompt
from model_host.model import EmbodiedLM
from model_host.train import CHECKPOINT
from tasks.base import Episode, StepRecord, Task
from tasks.prompts import planning_prompt

MAX_ANSWER_TOKENS = 40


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
        self.referrals: bool = config["train"].get("referrals", True)

    @torch.no_grad()
    def complete(self, body: str, obs: Observation) -> str:
        """The model's answer to a prompt body (``Q: … A:`` or a planning-loop prompt);
        the entity referrals are added as the checkpoint was trained. ValueError names a
        body or observation the model cannot read (model_host.batching.encode_prompt)."""
        e = encode_prompt(self.tokenizer, body, obs, self.referrals)
        if len(e.ids) + MAX_ANSWER_TOKENS > self.model.config.block_size:
            return ""  # longer than the model can read: an empty (failing) answer, not a crash
        states = torch.from_numpy(e.states)[None]
        out = self.model.generate(
            torch.tensor([e.ids]), torch.tensor([e.slots]), states,
            torch.ones(states.shape[:2], dtype=torch.bool),
            max_new_tokens=MAX_ANSWER_TOKENS, stop_token=self.eos,
        )  # fmt: skip
        return tok.decode(self.tokenizer, out[0]).strip()


class ModelPlanner:
    name = "model"

    def __init__(self, model: LoadedModel) -> None:
        self.model = model

    def answer(self, task: Task, episode: Episode, obs: Observation) -> str:
        return self.model.complete(qa_prompt(episode.question), obs)

    def next_step(
        self, task: Task, episode: Episode, obs: Observation, history: list[StepRecord]
    ) -> str:
        return self.model.complete(
            planning_prompt(episode.question, [r.step for r in history]), obs
        )
