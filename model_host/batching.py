"""Examples → tensors: token ids, observation slots, next-token targets and the loss mask.

A prompt is built piece by piece so that the model sees observations where PaLM-E puts
them. With entity referrals (the default) the prompt opens with ``Obj 1 is <obj_1>. …``
and every ``<obj_j>`` in the prompt (the referral, the instruction, the steps so far)
carries object j's state embedding added to the entity token's, so a question about
``<obj_3>`` has object 3 right where it is named; ``<observation>`` expands to one such
position per object. Without referrals (PaLM-E's ablation) there is no prefix, ``<obj_j>``
is plain text and ``<observation>`` is a run of object embeddings in id order, so the model
has to count to bind a name to an object. With the ViT encoder ``<observation>`` also (or,
without the state encoder, only) expands to the frame's TokenLearner tokens. Answer tokens
are always plain text; loss is on the answer and the closing <eos> only (prefix-LM).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
import torch
from tokenizers import Tokenizer

from bus.sim_messages import Observation
from model_host import text_path
from model_host.features import STATE_DIM, object_ids, state_matrix
from model_host.model import (
    FIRST_IMAGE_SLOT,
    IGNORE_INDEX,
    NO_TEXT,
    TEXT_SLOT,
    EmbodiedLMConfig,
)
from model_host.points import POINT, hide_point
from model_host.tokenizer import BOS, EOS, OBS, PAD, knows_points, special_id
from tasks.prompts import entity_prefix

PIECE_RE = re.compile(r"<obj_(\d+)>|<observation>")


@dataclass(frozen=True)
class PromptFormat:
    """How prompts become multimodal sentences for one model."""

    referrals: bool = True  # "Obj j is <obj_j>" and state on every entity mention
    state: bool = True  # object slots carry φ_state
    image_tokens: int = 0  # TokenLearner tokens per frame in <observation> (0: no ViT)
    text: bool = False  # the instruction's words carry the text encoder's states
    names: bool = False  # each object's referral carries its name's text state as well

    @classmethod
    def of(cls, config: EmbodiedLMConfig, referrals: bool = True) -> PromptFormat:
        tokens = config.n_learned_tokens if config.uses_vit else 0
        names = config.object_names and referrals and config.uses_state
        return cls(referrals, config.uses_state, tokens, config.text_dim > 0, names)


STATE_ONLY = PromptFormat()


@dataclass
class Encoded:
    """One example, unpadded."""

    ids: list[int]
    slots: list[int]
    answer_start: int  # index of the first answer token (len(ids) for a prompt alone)
    states: np.ndarray  # (n_objects, STATE_DIM), rows in ascending object id
    image: np.ndarray | None = None  # (H, W, 3) uint8 camera frame, for the ViT
    point: str | None = None  # the table point the prompt names, read as <point> (points.py)
    text_rows: list[int] | None = None  # per position, its row of text_states (NO_TEXT: none)
    text_states: np.ndarray | None = None  # (n_words, TEXT_DIM): the instruction's words


def full_prompt(obs: Observation, body: str, referrals: bool = True) -> str:
    """The text the model reads: the entity referrals (when used), then the task body."""
    return f"{entity_prefix(obs)} {body}" if referrals else body


def encode_prompt(
    tokenizer: Tokenizer, body: str, obs: Observation, fmt: PromptFormat = STATE_ONLY,
    image: np.ndarray | None = None,
) -> Encoded:  # fmt: skip
    """[<bos>] + the full prompt with observation slots; ValueError for a prompt naming an
    object the observation does not have, or an observation the model cannot read. With
    the text path the instruction's words carry the text encoder's states (text_path.py)."""
    if fmt.image_tokens and image is None:
        raise ValueError("this model reads camera frames: the request has none")
    referrals = fmt.referrals
    states = state_matrix(obs)
    ids_in_scene = object_ids(obs)
    row = {object_id: i for i, object_id in enumerate(ids_in_scene)}
    body, point = hide_point(body)
    if point is not None and not knows_points(tokenizer):
        raise ValueError(f"the prompt names the table point {point}; this model has not "
                         "learned to place at points (its tokenizer has no <point>)")  # fmt: skip
    ids, slots, text_rows = [special_id(tokenizer, BOS)], [TEXT_SLOT], [NO_TEXT]
    # text_states' first rows are the objects' names (in id order), then the instruction's
    names = None
    if fmt.names:
        by_id = {o.id: o.name for o in obs.objects}
        names = text_path.name_states([by_id[i] for i in ids_in_scene])
    first_word = 0 if names is None else len(names)

    def text(piece: str) -> None:
        if piece:
            encoded = tokenizer.encode(piece).ids
            ids.extend(encoded)
            slots.extend([TEXT_SLOT] * len(encoded))
            text_rows.extend([NO_TEXT] * len(encoded))

    def entity(j: int, text_row: int = NO_TEXT) -> None:
        if j not in row:
            raise ValueError(
                f"prompt names <obj_{j}> but the scene's objects are "
                f"{', '.join(f'<obj_{i}>' for i in ids_in_scene)}"
            )
        ids.append(special_id(tokenizer, f"<obj_{j}>"))
        slots.append(row[j] if referrals and fmt.state else TEXT_SLOT)
        text_rows.append(text_row)

    def pieces(prompt: str) -> None:
        at = 0
        for match in PIECE_RE.finditer(prompt):
            text(prompt[at : match.start()])
            at = match.end()
            if match.group(1) is not None:
                entity(int(match.group(1)))
                continue
            if fmt.state and referrals:  # every object, each position tagged with its entity
                ids.extend(special_id(tokenizer, f"<obj_{j}>") for j in ids_in_scene)
                slots.extend(range(len(ids_in_scene)))
                if names is not None:  # and its name's state
                    text_rows.extend(range(len(ids_in_scene)))
            elif fmt.state:  # bare object embeddings, in id order
                ids.extend([special_id(tokenizer, OBS)] * len(ids_in_scene))
                slots.extend(range(len(ids_in_scene)))
            ids.extend([special_id(tokenizer, OBS)] * fmt.image_tokens)  # the frame's tokens
            slots.extend(FIRST_IMAGE_SLOT - k for k in range(fmt.image_tokens))
            text_rows.extend([NO_TEXT] * (len(ids) - len(text_rows)))
        text(prompt[at:])

    cut = text_path.split_body(body) if fmt.text else None
    text_states = names
    if cut is None:
        pieces(full_prompt(obs, body, referrals))
    else:
        pieces(full_prompt(obs, cut.before.rstrip(), referrals))
        said = text_path.words(cut.instruction)
        text_states = text_path.word_states(said)
        if names is not None:
            text_states = np.concatenate([names, text_states])
        for k, word in enumerate(said, start=first_word):
            found = PIECE_RE.fullmatch(word)
            if found is not None and found.group(1) is not None:
                entity(int(found.group(1)), k)
                continue
            ids.append(special_id(tokenizer, POINT if word == POINT else PAD))
            slots.append(TEXT_SLOT)
            text_rows.append(k)
        pieces(cut.after)
    return Encoded(ids, slots, len(ids), states, image if fmt.image_tokens else None, point,
                   text_rows, text_states)  # fmt: skip


def encode_example(
    tokenizer: Tokenizer, body: str, answer: str, obs: Observation,
    fmt: PromptFormat = STATE_ONLY, image: np.ndarray | None = None,
) -> Encoded:  # fmt: skip
    encoded = encode_prompt(tokenizer, body, obs, fmt, image)
    answer, point = hide_point(answer)
    if point is not None and point != encoded.point:
        raise ValueError(f"the answer {answer!r} places at {point}, a point the prompt does "
                         f"not name ({encoded.point})")  # fmt: skip
    answer_ids = [*tokenizer.encode(" " + answer).ids, special_id(tokenizer, EOS)]
    encoded.ids.extend(answer_ids)
    encoded.slots.extend([TEXT_SLOT] * len(answer_ids))
    encoded.text_rows.extend([NO_TEXT] * len(answer_ids))
    return encoded


@dataclass
class Batch:
    idx: torch.Tensor  # (B, T) int64
    slots: torch.Tensor  # (B, T) int64
    targets: torch.Tensor  # (B, T) int64, IGNORE_INDEX outside the answer
    loss_mask: torch.Tensor  # (B, T) bool
    states: torch.Tensor  # (B, N, STATE_DIM)
    state_mask: torch.Tensor  # (B, N) bool
    images: torch.Tensor | None = None  # (B, 3, H, W) in [0, 1], for the ViT
    text_rows: torch.Tensor | None = None  # (B, T) int64, NO_TEXT where no text state
    text_states: torch.Tensor | None = None  # (B, W, TEXT_DIM), the instructions' words


def text_tensors(
    examples: list[Encoded], length: int, left: bool = False
) -> tuple[torch.Tensor | None, torch.Tensor | None]:
    """The examples' text rows (B, length), padded on the right (or ``left``), and their
    word states (B, W, TEXT_DIM); (None, None) when no example has any."""
    if all(e.text_states is None for e in examples):
        return None, None
    words = max(1, max(len(e.text_states) for e in examples if e.text_states is not None))
    rows = torch.full((len(examples), length), NO_TEXT, dtype=torch.long)
    states = torch.zeros((len(examples), words, text_path.TEXT_DIM))
    for i, e in enumerate(examples):
        t = len(e.text_rows)
        if left:
            rows[i, length - t :] = torch.tensor(e.text_rows)
        else:
            rows[i, :t] = torch.tensor(e.text_rows)
        if e.text_states is not None:
            states[i, : len(e.text_states)] = torch.from_numpy(e.text_states)
    return rows, states


def image_tensor(frames: list[np.ndarray]) -> torch.Tensor:
    """(H, W, 3) uint8 frames -> (B, 3, H, W) floats in [0, 1]."""
    return torch.from_numpy(np.stack(frames)).permute(0, 3, 1, 2).float() / 255.0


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
    frames = [e.image for e in examples if e.image is not None]
    if frames and len(frames) != b:
        raise ValueError("a batch mixes examples with and without camera frames")
    images = image_tensor(frames) if frames else None
    text_rows, text_states = text_tensors(examples, length)
    return Batch(idx, slots, targets, targets != IGNORE_INDEX, states, state_mask, images,
                 text_rows, text_states)  # fmt: skip
