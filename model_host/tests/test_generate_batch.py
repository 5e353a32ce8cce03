"""Batched greedy decoding gives exactly the tokens of one-at-a-time decoding.

A tiny random model covers the mechanics (left padding, per-row positions, per-row stop
tokens, the block_size limit, the ViT path); model_host/tests/test_serving.py does the same
with the shipped checkpoint on real prompts and sim scenes.
"""

from __future__ import annotations

import pytest
import torch

from model_host.model import FIRST_IMAGE_SLOT, TEXT_SLOT, EmbodiedLM, EmbodiedLMConfig

VOCAB = 24
N_OBJ = 4
STATE_DIM = 6
IMAGE_SIZE = 16
K_TOKENS = 4
PAD = 0
LENGTHS = (5, 12, 9, 3, 12)  # prompt lengths of the batch rows (different on purpose)
N_NEW = 10


def tiny_model(encoder: str = "state", block_size: int = 64, seed: int = 0) -> EmbodiedLM:
    torch.manual_seed(seed)
    config = EmbodiedLMConfig(
        vocab_size=VOCAB, block_size=block_size, n_layer=2, n_head=2, n_embd=32,
        state_dim=STATE_DIM, image_size=IMAGE_SIZE, patch_size=4, vit_layers=1, vit_embd=16,
        n_learned_tokens=K_TOKENS, encoder=encoder,
    )  # fmt: skip
    return EmbodiedLM(config).eval()


def prompts(encoder: str, seed: int = 0) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """(ids, slots) per row; object slots near the start, image slots where they fit."""
    g = torch.Generator().manual_seed(seed)
    rows = []
    for length in LENGTHS:
        ids = torch.randint(1, VOCAB, (length,), generator=g)
        slots = torch.full((length,), TEXT_SLOT, dtype=torch.long)
        if encoder in ("state", "both") and length >= 3:
            slots[1:3] = torch.tensor([length % N_OBJ, (length + 1) % N_OBJ])
        if encoder in ("vit", "both") and length >= 3 + K_TOKENS:
            slots[3 : 3 + K_TOKENS] = FIRST_IMAGE_SLOT - torch.arange(K_TOKENS)
        rows.append((ids, slots))
    return rows


def left_pad(rows: list[tuple[torch.Tensor, torch.Tensor]]):
    length = max(len(ids) for ids, _ in rows)
    idx = torch.full((len(rows), length), PAD, dtype=torch.long)
    slots = torch.full((len(rows), length), TEXT_SLOT, dtype=torch.long)
    mask = torch.zeros((len(rows), length), dtype=torch.bool)
    for r, (ids, s) in enumerate(rows):
        idx[r, length - len(ids) :], slots[r, length - len(ids) :] = ids, s
        mask[r, length - len(ids) :] = True
    return idx, slots, mask


def inputs(encoder: str, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed + 100)
    n = len(LENGTHS)
    return dict(
        states=torch.randn(n, N_OBJ, STATE_DIM, generator=g),
        state_mask=torch.ones(n, N_OBJ, dtype=torch.bool),
        images=torch.rand(n, 3, IMAGE_SIZE, IMAGE_SIZE, generator=g),
    )


def one_at_a_time(model: EmbodiedLM, rows, extra, **kwargs) -> list[list[int]]:
    out = []
    for r, (ids, slots) in enumerate(rows):
        out += model.generate(
            ids[None], slots[None], extra["states"][r : r + 1], extra["state_mask"][r : r + 1],
            extra["images"][r : r + 1], **kwargs,
        )  # fmt: skip
    return out


@pytest.mark.parametrize("encoder", ["state", "vit", "both"])
def test_batch_matches_one_at_a_time(encoder: str) -> None:
    model = tiny_model(encoder)
    rows, extra = prompts(encoder), inputs(encoder)
    want = one_at_a_time(model, rows, extra, max_new_tokens=N_NEW)
    idx, slots, mask = left_pad(rows)
    got = model.generate_batch(idx, slots, mask, **extra, max_new_tokens=N_NEW)
    assert got == want
    assert all(len(g) == N_NEW for g in got)


def test_rows_stop_at_their_own_stop_token() -> None:
    model = tiny_model("state", seed=3)
    rows, extra = prompts("state", seed=3), inputs("state", seed=3)
    free = one_at_a_time(model, rows, extra, max_new_tokens=N_NEW)
    stop = free[1][2]  # some row produces it mid-way; others may never
    want = one_at_a_time(model, rows, extra, max_new_tokens=N_NEW, stop_token=stop)
    assert any(len(w) < N_NEW for w in want) and any(len(w) == N_NEW for w in want)
    idx, slots, mask = left_pad(rows)
    got = model.generate_batch(idx, slots, mask, **extra, max_new_tokens=N_NEW, stop_token=stop)
    assert got == want


def test_rows_stop_at_their_own_block_size() -> None:
    """A long row hits block_size while a short one keeps decoding, as each would alone."""
    model = tiny_model("state", block_size=16)
    rows, extra = prompts("state"), inputs("state")
    want = one_at_a_time(model, rows, extra, max_new_tokens=N_NEW)
    assert sorted({len(w) for w in want}) == [5, 8, N_NEW]  # 16 - 12 + 1, 16 - 9 + 1, free
    idx, slots, mask = left_pad(rows)
    assert model.generate_batch(idx, slots, mask, **extra, max_new_tokens=N_NEW) == want


def test_padding_must_be_on_the_left() -> None:
    model = tiny_model()
    idx, slots, mask = left_pad(prompts("state"))
    with pytest.raises(ValueError, match="left-padded"):
        model.generate_batch(idx, slots, mask.flip(1), **inputs("state"))
