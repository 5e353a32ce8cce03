"""Fast CPU tests for EmbodiedLM: shapes, loss masking, invariance, KV cache, freezing."""

from __future__ import annotations

import pytest
import torch

from model_host.model import (
    FIRST_IMAGE_SLOT,
    IGNORE_INDEX,
    TEXT_SLOT,
    EmbodiedLM,
    EmbodiedLMConfig,
    StateEncoder,
)

VOCAB = 24
N_OBJ = 3
STATE_DIM = 6
IMAGE_SIZE = 16
K_TOKENS = 4
SEQ = 12
BATCH = 2
OVERFIT_STEPS = 300
OVERFIT_TARGET_LOSS = 0.1


def tiny_config(encoder: str = "state", **overrides: object) -> EmbodiedLMConfig:
    base = dict(
        vocab_size=VOCAB,
        block_size=64,
        n_layer=2,
        n_head=2,
        n_embd=32,
        state_dim=STATE_DIM,
        image_size=IMAGE_SIZE,
        patch_size=4,
        vit_layers=1,
        vit_embd=16,
        n_learned_tokens=K_TOKENS,
        encoder=encoder,
    )
    base.update(overrides)
    return EmbodiedLMConfig(**base)


def make_batch(encoder: str, seed: int = 0) -> dict[str, torch.Tensor]:
    """Text, then (per encoder) object slots and image slots, then more text."""
    g = torch.Generator().manual_seed(seed)
    idx = torch.randint(0, VOCAB, (BATCH, SEQ), generator=g)
    slots = torch.full((BATCH, SEQ), TEXT_SLOT, dtype=torch.long)
    if encoder in ("state", "both"):
        slots[:, 1 : 1 + N_OBJ] = torch.arange(N_OBJ)
    if encoder in ("vit", "both"):
        slots[:, 5 : 5 + K_TOKENS] = FIRST_IMAGE_SLOT - torch.arange(K_TOKENS)
    loss_mask = torch.zeros(BATCH, SEQ, dtype=torch.bool)
    loss_mask[:, -3:] = True
    return dict(
        idx=idx,
        obs_slots=slots,
        states=torch.randn(BATCH, N_OBJ, STATE_DIM, generator=g),
        state_mask=torch.ones(BATCH, N_OBJ, dtype=torch.bool),
        images=torch.rand(BATCH, 3, IMAGE_SIZE, IMAGE_SIZE, generator=g),
        targets=torch.randint(0, VOCAB, (BATCH, SEQ), generator=g),
        loss_mask=loss_mask,
    )


@pytest.mark.parametrize("encoder", ["state", "vit", "both"])
def test_forward_shapes(encoder: str) -> None:
    torch.manual_seed(0)
    model = EmbodiedLM(tiny_config(encoder))
    batch = make_batch(encoder)
    logits, loss = model(**batch)
    assert logits.shape == (BATCH, SEQ, VOCAB)
    assert loss is not None and loss.ndim == 0 and torch.isfinite(loss)
    no_targets = {k: v for k, v in batch.items() if k not in ("targets", "loss_mask")}
    assert model(**no_targets)[1] is None
    assert (model.phi_state is not None) == (encoder != "vit")
    assert (model.phi_vit is not None) == (encoder != "state")


def test_same_seed_same_model_and_state_dict_round_trip() -> None:
    torch.manual_seed(3)
    a = EmbodiedLM(tiny_config("both"))
    torch.manual_seed(3)
    b = EmbodiedLM.from_config(a.config_dict())
    sd = a.state_dict()
    assert sd.keys() == b.state_dict().keys()
    assert all(torch.equal(sd[k], b.state_dict()[k]) for k in sd)
    assert len({t.data_ptr() for t in sd.values()}) == len(sd)  # no shared tensors
    c = EmbodiedLM(tiny_config("both"))
    c.load_state_dict(sd, strict=True)
    batch = make_batch("both")
    assert torch.equal(a(**batch)[0], c(**batch)[0])


def test_loss_only_counts_masked_positions() -> None:
    torch.manual_seed(0)
    model = EmbodiedLM(tiny_config("both"))
    batch = make_batch("both")
    _, loss = model(**batch)
    changed = dict(batch)
    targets = batch["targets"].clone()
    targets[~batch["loss_mask"]] = (targets[~batch["loss_mask"]] + 1) % VOCAB
    changed["targets"] = targets
    _, loss_changed = model(**changed)
    assert torch.equal(loss, loss_changed)
    targets_in = batch["targets"].clone()
    targets_in[batch["loss_mask"]] = (targets_in[batch["loss_mask"]] + 1) % VOCAB
    assert not torch.equal(loss, model(**{**batch, "targets": targets_in})[1])
    # ignore_index also excludes a position
    ignored = batch["targets"].clone()
    ignored[:, -1] = IGNORE_INDEX
    assert not torch.equal(loss, model(**{**batch, "targets": ignored})[1])


def test_state_encoder_is_object_order_invariant() -> None:
    torch.manual_seed(0)
    model = EmbodiedLM(tiny_config("state")).eval()
    batch = make_batch("state")
    perm = torch.tensor([2, 0, 1])  # new object i is old object perm[i]
    inverse = torch.argsort(perm)
    states = batch["states"][:, perm]
    slots = batch["obs_slots"].clone()
    obj = slots >= 0
    slots[obj] = inverse[slots[obj]]
    logits, _ = model(batch["idx"], batch["obs_slots"], batch["states"], batch["state_mask"])
    logits_perm, _ = model(batch["idx"], slots, states, batch["state_mask"])
    torch.testing.assert_close(logits, logits_perm, rtol=0, atol=1e-6)


def test_a_state_encoder_reads_only_the_features_it_was_trained_on() -> None:
    # a checkpoint from before a feature was appended (model_host.features) reads as before
    encoder = StateEncoder(STATE_DIM, 16)
    states = torch.randn(2, N_OBJ, STATE_DIM + 1)
    widened = states.clone()
    widened[..., STATE_DIM] = 7.0
    assert torch.equal(encoder(states), encoder(widened))
    assert torch.equal(encoder(states), encoder(states[..., :STATE_DIM]))


def test_masked_object_reference_is_rejected() -> None:
    model = EmbodiedLM(tiny_config("state"))
    batch = make_batch("state")
    mask = batch["state_mask"].clone()
    mask[0, 1] = False
    with pytest.raises(ValueError, match="masked out"):
        model(batch["idx"], batch["obs_slots"], batch["states"], mask)


def naive_greedy(
    model: EmbodiedLM, batch: dict[str, torch.Tensor], b: int, n_new: int
) -> list[int]:
    """Greedy decoding that recomputes the whole sequence every step (no cache)."""
    idx = batch["idx"][b : b + 1]
    slots = batch["obs_slots"][b : b + 1]
    out: list[int] = []
    with torch.no_grad():
        for _ in range(n_new):
            logits, _ = model(
                idx,
                slots,
                batch["states"][b : b + 1],
                batch["state_mask"][b : b + 1],
                batch["images"][b : b + 1],
            )
            token = int(logits[0, -1].argmax())
            out.append(token)
            idx = torch.cat([idx, torch.tensor([[token]])], dim=1)
            slots = torch.cat([slots, torch.tensor([[TEXT_SLOT]])], dim=1)
    return out


@pytest.mark.parametrize("encoder", ["state", "both"])
def test_kv_cache_generate_matches_naive_greedy(encoder: str) -> None:
    torch.manual_seed(1)
    model = EmbodiedLM(tiny_config(encoder)).eval()
    batch = make_batch(encoder)
    n_new = 10
    got = model.generate(
        batch["idx"],
        batch["obs_slots"],
        batch["states"],
        batch["state_mask"],
        batch["images"],
        max_new_tokens=n_new,
    )
    want = [naive_greedy(model, batch, b, n_new) for b in range(BATCH)]
    assert got == want
    assert all(len(g) == n_new for g in got)


def test_chunked_cache_matches_full_forward() -> None:
    """A multi-token chunk after a cache (the attn_mask path) equals one full pass."""
    torch.manual_seed(2)
    model = EmbodiedLM(tiny_config("state")).eval()
    batch = make_batch("state")
    x = model.embed(batch["idx"], batch["obs_slots"], batch["states"], batch["state_mask"])
    with torch.no_grad():
        full, _ = model._decode(x)
        split = SEQ - 4
        _, cache = model._decode(x[:, :split])
        tail, _ = model._decode(x[:, split:], cache)
    torch.testing.assert_close(tail, full[:, split:], rtol=1e-5, atol=1e-5)


def test_generate_stop_token_and_prompt_mask() -> None:
    torch.manual_seed(1)
    model = EmbodiedLM(tiny_config("state")).eval()
    batch = make_batch("state")
    n_new = 12
    full = model.generate(
        batch["idx"], batch["obs_slots"], batch["states"], batch["state_mask"], max_new_tokens=n_new
    )
    stop = full[0][2]
    first_stop = full[0].index(stop)
    stopped = model.generate(
        batch["idx"][:1],
        batch["obs_slots"][:1],
        batch["states"][:1],
        max_new_tokens=n_new,
        stop_token=stop,
    )
    assert stopped == [full[0][:first_stop]]
    # Left padding dropped via prompt_mask gives the same result as the unpadded prompt.
    pad = 3
    idx = torch.cat([torch.zeros(BATCH, pad, dtype=torch.long), batch["idx"]], dim=1)
    slots = torch.cat([torch.full((BATCH, pad), TEXT_SLOT), batch["obs_slots"]], dim=1)
    mask = torch.ones_like(idx, dtype=torch.bool)
    mask[:, :pad] = False
    padded = model.generate(
        idx, slots, batch["states"], batch["state_mask"], max_new_tokens=n_new, prompt_mask=mask
    )
    assert padded == full


def test_freeze_backbone_trains_only_encoders() -> None:
    torch.manual_seed(0)
    model = EmbodiedLM(tiny_config("both", freeze_backbone=True))
    backbone = {n: p.detach().clone() for n, p in model.backbone().named_parameters()}
    encoders = {
        n: p.detach().clone()
        for n, p in model.named_parameters()
        if n.startswith(("phi_state.", "phi_vit."))
    }
    trainable = model.trainable_parameters()
    assert 0 < model.num_params(trainable_only=True) < model.num_params()
    assert sum(p.numel() for p in trainable) == sum(p.numel() for p in encoders.values())
    opt = torch.optim.AdamW(trainable, lr=1e-2)
    _, loss = model(**make_batch("both"))
    loss.backward()
    opt.step()
    for n, p in model.backbone().named_parameters():
        assert torch.equal(p, backbone[n]), n
    after = dict(model.named_parameters())
    unchanged = [n for n in encoders if torch.equal(after[n], encoders[n])]
    assert unchanged == []


def test_tiny_overfit() -> None:
    """4 fixed examples whose answer depends on the object states: loss must go < 0.1."""
    torch.manual_seed(0)
    model = EmbodiedLM(tiny_config("state"))
    n_ex = 4
    batch = make_batch("state", seed=5)
    g = torch.Generator().manual_seed(7)
    idx = torch.randint(0, VOCAB, (1, SEQ), generator=g).expand(n_ex, SEQ).clone()
    slots = torch.full((n_ex, SEQ), TEXT_SLOT, dtype=torch.long)
    slots[:, 1 : 1 + N_OBJ] = torch.arange(N_OBJ)
    states = torch.randn(n_ex, N_OBJ, STATE_DIM, generator=g)  # only states differ
    targets = torch.randint(0, VOCAB, (n_ex, SEQ), generator=g)
    loss_mask = batch["loss_mask"][:1].expand(n_ex, SEQ)
    opt = torch.optim.AdamW(model.trainable_parameters(), lr=3e-3, weight_decay=0.0)
    loss = None
    for step in range(OVERFIT_STEPS):  # noqa: B007 - step is reported on failure
        _, loss = model(idx, slots, states, None, None, targets, loss_mask)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if loss.item() < OVERFIT_TARGET_LOSS:
            break
    assert loss is not None and loss.item() < OVERFIT_TARGET_LOSS, (step, loss.item())
    print(f"overfit: loss {loss.item():.4f} after {step + 1} steps")


def test_position_offsets_shift_only_the_position_embeddings():
    config = EmbodiedLMConfig(vocab_size=50, block_size=32, n_layer=1, n_embd=16, n_head=2)
    model = EmbodiedLM(config).eval()
    idx = torch.randint(0, 50, (2, 6))
    slots = torch.full_like(idx, TEXT_SLOT)
    plain, _ = model(idx, slots)
    zero, _ = model(idx, slots, pos_offset=torch.tensor([0, 0]))
    shifted, _ = model(idx, slots, pos_offset=torch.tensor([0, 5]))
    assert torch.equal(plain, zero) and torch.equal(plain[0], shifted[0])
    assert not torch.allclose(plain[1], shifted[1])
    with pytest.raises(ValueError, match="sequence length 33 > block_size 32"):
        model(idx, slots, pos_offset=torch.tensor([0, 27]))
