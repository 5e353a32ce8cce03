"""Examples → tensors: token ids, observation slots, next-token targets and the loss mask.

A prompt is built piece by piece so that the model sees observations where PaLM-E puts
them: in each entity referral ``Obj j is <obj_j>.`` the ``<obj_j>`` position carries object
j's state embedding (added to the entity token's), and ``<observation>`` expands to one such
position per object in the scene.
Everywhere else ``<obj_j>`` is an ordinary text token (answers name objects that way).
Loss is on the answer and the closing <eos> only (prefix-LM).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
import torch
from tokenizers import Tokenizer

from bus.sim_messages import Observation
from model_host.features import STATE_DIM, state_matrix
from model_host.model import IGNORE_INDEX, TEXT_SLOT
from model_host.tokenizer import BOS, EOS, PAD, special_id

PIECE_RE = re.compile(r"Obj (\d+) is <obj_\1>|<observation>")


@dataclass
class Encoded:
    """One example, unpadded."""

    ids: list[int]
    slots: list[int]
    answer_start: int  # index of the first answer token (len(ids) for a prompt alone)
    states: np.ndarray  # (n_objects, STATE_DIM)


def encode_prompt(tokenizer: Tokenizer, prompt: str, obs: Observation) -> Encoded:
    """[<bos>] + the prompt with observation slots; ValueError for a prompt naming an object
    the observation does not have."""
    states = state_matrix(obs)
    n = states.shape[0]
    ids, slots = [special_id(tokenizer, BOS)], [TEXT_SLOT]
    at = 0

    def text(piece: str) -> None:
        if piece:
            encoded = tokenizer.encode(piece).ids
            ids.extend(encoded)
            slots.extend([TEXT_SLOT] * len(encoded))

    for match in PIECE_RE.finditer(prompt):
        text(prompt[at : match.start()])
        at = match.end()
        if match.group(1) is not None:
            j = int(match.group(1))
            if not 1 <= j <= n:
                raise ValueError(f"prompt names <obj_{j}> but the scene has {n} objects")
            text(f"Obj {j} is ")
            ids.append(special_id(tokenizer, f"<obj_{j}>"))
            slots.append(j - 1)
        else:  # the observation: every object, each position tagged with its entity token
            ids.extend(special_id(tokenizer, f"<obj_{k + 1}>") for k in range(n))
            slots.extend(range(n))
    text(prompt[at:])
    return Encoded(ids, slots, len(ids), states)


def encode_example(tokenizer: Tokenizer, prompt: str, answer: str, obs: Observation) -> Encoded:
    encoded = encode_prompt(tokenizer, prompt, obs)
    answer_ids = [*tokenizer.encode(" " + answer).ids, special_id(tokenizer, EOS)]
    encoded.ids.extend(answer_ids)
    encoded.slots.extend([TEXT_SLOT] * len(answer_ids))
    return encoded


@dataclass
class Batch:
    idx: torch.Tensor  # (B, T) int64
    slots: torch.Tensor  # (B, T) int64
    targets: torch.Tensor  # (B, T) int64, IGNORE_INDEX outside the answer
    loss_mask: torch.Tensor  # (B, T) bool
    states: torch.Tensor  # (B, N, STATE_DIM)
    state_mask: torch.Tensor  # (B, N) bool


def collate(tokenizer: Tokenizer, examples: list[Encoded]) -> Batch:
    """Right-pad to the longest example; targets are the next token within the answer."""
    pad = special_id(tokenizer, PAD)
    length = max(len(e.ids) for e in examples)
    n_obj = max(e.states.shape[0] for e in examples)
    b = len(examples)
    idx = torch.full((b, length), pad, dtype=torch.long)
    slots = torch.full((b, length), TEXT_SLOT, dtype=torch.long)
    targets = torch.full((b, length), IGNORE_INDEX, dtype=torch.long)
    states = torch.zeros((b, n_obj, STATE_DIM))
    state_mask = torch.zeros((b, n_obj), dtype=torch.bool)
    for i, e in enumerate(examples):
        t = len(e.ids)
        idx[i, :t] = torch.tensor(e.ids)
        slots[i, :t] = torch.tensor(e.slots)
        # position p predicts token p + 1; only answer tokens are learned
        for p in range(e.answer_start - 1, t - 1):
            targets[i, p] = e.ids[p + 1]
        states[i, : e.states.shape[0]] = torch.from_numpy(e.states)
        state_mask[i, : e.states.shape[0]] = True
    return Batch(idx, slots, targets, targets != IGNORE_INDEX, states, state_mask)
