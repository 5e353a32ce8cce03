"""Many prompts through a LoadedModel at once: what the model service decodes per batch.

:func:`complete_batch` gives, for each (prompt body, observation), exactly the text that
``LoadedModel.complete`` would, but encodes every prompt first, left-pads them into one
batch and runs :meth:`EmbodiedLM.generate_batch`, so N waiting requests cost one decode
pass per token instead of N. A prompt the model cannot read is reported per item rather
than failing the batch. Prompt bodies come from the same functions the planner uses.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from bus.sim_messages import Observation
from model_host import tokenizer as tok
from model_host.batching import Encoded, encode_prompt, image_tensor, text_tensors
from model_host.datagen import qa_prompt
from model_host.features import STATE_DIM
from model_host.model import TEXT_SLOT
from model_host.planner import MAX_ANSWER_TOKENS, LoadedModel
from model_host.points import show_point
from tasks.prompts import planning_prompt


def step_body(instruction: str, steps_so_far: list[str]) -> str:
    """The planning-loop prompt body, as ModelPlanner.next_step builds it."""
    return planning_prompt(instruction, steps_so_far)


def answer_body(question: str) -> str:
    """The question-answering prompt body, as ModelPlanner.answer builds it."""
    return qa_prompt(question)


@dataclass
class Completion:
    """One item's result. ``error`` says why the model could not read the prompt (then
    ``text`` is what ``complete`` returns in that case, or "" where it would raise)."""

    text: str = ""
    error: str = ""
    prompt_tokens: int = 0
    new_tokens: int = 0


def encode(
    loaded: LoadedModel, body: str, obs: Observation, frame: np.ndarray | None = None
) -> Encoded:
    """The prompt as ``LoadedModel.complete`` encodes it (ValueError when it cannot)."""
    return encode_prompt(loaded.tokenizer, body, obs, loaded.format, frame)


def fits(loaded: LoadedModel, encoded: Encoded) -> bool:
    """Whether the prompt leaves room for an answer, as ``complete`` requires."""
    return len(encoded.ids) + MAX_ANSWER_TOKENS <= loaded.model.config.block_size


@torch.no_grad()
def complete_batch(
    loaded: LoadedModel,
    items: Sequence[tuple[str, Observation]],
    frames: Sequence[np.ndarray | None] | None = None,
) -> list[Completion]:
    """Greedy answers to every (prompt body, observation), decoded as one batch; ``frames``
    (one camera frame per item) are for a checkpoint with the ViT encoder."""
    results = [Completion() for _ in items]
    ready: list[tuple[int, Encoded]] = []
    block_size = loaded.model.config.block_size
    for i, (body, obs) in enumerate(items):
        try:
            encoded = encode(loaded, body, obs, None if frames is None else frames[i])
        except ValueError as error:
            results[i].error = str(error)
            continue
        results[i].prompt_tokens = len(encoded.ids)
        if not fits(loaded, encoded):
            results[i].error = (
                f"the prompt is {len(encoded.ids)} tokens; with {MAX_ANSWER_TOKENS} for the "
                f"answer that exceeds the model's context of {block_size}"
            )
            continue
        ready.append((i, encoded))
    if not ready:
        return results
    pad = tok.special_id(loaded.tokenizer, tok.PAD)
    length = max(len(e.ids) for _, e in ready)
    n_obj = max(e.states.shape[0] for _, e in ready)
    b = len(ready)
    idx = torch.full((b, length), pad, dtype=torch.long)
    slots = torch.full((b, length), TEXT_SLOT, dtype=torch.long)
    mask = torch.zeros((b, length), dtype=torch.bool)
    states = torch.zeros((b, n_obj, STATE_DIM))
    state_mask = torch.zeros((b, n_obj), dtype=torch.bool)
    for row, (_, e) in enumerate(ready):
        t = len(e.ids)
        idx[row, length - t :] = torch.tensor(e.ids)
        slots[row, length - t :] = torch.tensor(e.slots)
        mask[row, length - t :] = True
        states[row, : e.states.shape[0]] = torch.from_numpy(e.states)
        state_mask[row, : e.states.shape[0]] = True
    images = [e.image for _, e in ready]
    text_rows, text_states = text_tensors([e for _, e in ready], length, left=True)
    out = loaded.model.generate_batch(
        idx, slots, mask, states, state_mask,
        None if any(image is None for image in images) else image_tensor(images),
        max_new_tokens=MAX_ANSWER_TOKENS, stop_token=loaded.eos,
        text_rows=text_rows, text_states=text_states,
    )  # fmt: skip
    for (i, encoded), new in zip(ready, out, strict=True):
        results[i].new_tokens = len(new)
        try:
            results[i].text = show_point(tok.decode(loaded.tokenizer, new).strip(), encoded.point)
        except ValueError as error:  # a point the prompt never named: a failed step
            results[i].error = str(error)
    return results
