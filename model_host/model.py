"""EmbodiedLM: a decoder-only transformer over multimodal sentences (nanoGPT style).

A "multimodal sentence" is a token sequence in which some positions are not text but
encoder outputs living in the token-embedding space (PaLM-E, Driess et al. 2023):

* ``obs_slots[b, t] == -1``      ordinary text, embedded with ``wte``;
* ``obs_slots[b, t] == j >= 0``  the φ_state embedding of object ``j`` (an MLP over its
  state vector), used for entity referrals (``Obj 3 is <obj_3>``) and for observation
  placeholder runs;
* ``obs_slots[b, t] == -2 - k``  TokenLearner token ``k`` of the example's camera frame
  (φ_vit: a small ViT followed by TokenLearner, Ryoo et al. 2021).

At an object position the token (the entity token <obj_j>) is embedded too and the object's
state embedding is added to it; at an image position the token id is ignored. With the
text path (``text_dim`` > 0, model_host/text_path.py) a position whose ``text_rows[b, t]``
is a row r >= 0 also adds the projection of ``text_states[b, r]``, a pretrained text
encoder's state of one of the instruction's words.

Training is prefix-LM: cross-entropy only where ``loss_mask`` is true (the answer).
Decoding is greedy with a per-layer KV cache: :meth:`EmbodiedLM.generate` decodes examples
one at a time; :meth:`EmbodiedLM.generate_batch` decodes a left-padded batch together (a
key-padding mask and per-row positions) and gives the same tokens, for serving many requests
at once.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Literal

import torch
import torch.nn as nn
from torch import Tensor
from torch.nn import functional as F

TEXT_SLOT = -1  # obs_slots value for an ordinary text position
FIRST_IMAGE_SLOT = -2  # obs_slots value -2 - k selects TokenLearner token k
NO_TEXT = -1  # text_rows value for a position without a text-encoder state
IGNORE_INDEX = -100  # target value that never contributes to the loss
INIT_STD = 0.02  # nanoGPT / GPT-2 weight init
MLP_EXPANSION = 4  # hidden width of a transformer MLP, in multiples of the embedding
TOKENLEARNER_HIDDEN = 64  # hidden width of the MLP that computes TokenLearner maps
LN_EPS = 1e-5

EncoderKind = Literal["state", "vit", "both"]
KVCache = list[tuple[Tensor, Tensor]]  # one (keys, values) pair per layer, (B, H, T, D)


@dataclass
class EmbodiedLMConfig:
    """Hyper-parameters; ``asdict(config)`` round-trips through :meth:`from_config`."""

    vocab_size: int
    block_size: int = 512
    n_layer: int = 4
    n_head: int = 4
    n_embd: int = 128
    dropout: float = 0.0
    state_dim: int = 32  # width of one object's state vector
    image_size: int = 64
    patch_size: int = 8
    vit_layers: int = 2
    vit_embd: int = 96
    n_learned_tokens: int = 8  # TokenLearner output tokens per frame
    encoder: EncoderKind = "state"
    freeze_backbone: bool = False
    text_dim: int = 0  # width of the text encoder's word states (0: no text path)
    object_names: bool = False  # each object's referral also carries its name's text state

    def __post_init__(self) -> None:
        if self.encoder not in ("state", "vit", "both"):
            raise ValueError(f"encoder must be 'state', 'vit' or 'both', not {self.encoder!r}")
        if self.n_embd % self.n_head or self.vit_embd % self.n_head:
            raise ValueError("n_embd and vit_embd must be divisible by n_head")
        if self.image_size % self.patch_size:
            raise ValueError("image_size must be divisible by patch_size")
        if self.object_names and not self.text_dim:
            raise ValueError("object_names needs the text path (text_dim > 0)")

    @property
    def uses_state(self) -> bool:
        return self.encoder in ("state", "both")

    @property
    def uses_vit(self) -> bool:
        return self.encoder in ("vit", "both")


# --------------------------------------------------------------------------- blocks


class SelfAttention(nn.Module):
    """Multi-head self-attention, causal or not, with an optional KV cache."""

    def __init__(self, n_embd: int, n_head: int, dropout: float, causal: bool) -> None:
        super().__init__()
        self.n_head = n_head
        self.causal = causal
        self.dropout = dropout
        self.c_attn = nn.Linear(n_embd, 3 * n_embd)
        self.c_proj = nn.Linear(n_embd, n_embd)
        self.resid_dropout = nn.Dropout(dropout)

    def forward(
        self,
        x: Tensor,
        past: tuple[Tensor, Tensor] | None = None,
        attn_mask: Tensor | None = None,
    ) -> tuple[Tensor, tuple[Tensor, Tensor]]:
        """Return the attention output and the (keys, values) including this chunk.

        ``attn_mask`` (bool, broadcastable to (B, H, T, past + T), True = may attend) replaces
        the built-in causal mask; batched decoding uses it to hide left padding.
        """
        B, T, C = x.shape
        q, k, v = self.c_attn(x).split(C, dim=2)
        q, k, v = (z.view(B, T, self.n_head, C // self.n_head).transpose(1, 2) for z in (q, k, v))
        if past is not None:
            k = torch.cat([past[0], k], dim=2)
            v = torch.cat([past[1], v], dim=2)
        is_causal = False
        if attn_mask is None and self.causal and T > 1:
            if k.size(2) == T:
                is_causal = True
            else:  # chunk after a cache: query i sits at absolute position past_len + i
                past_len = k.size(2) - T
                attn_mask = torch.ones(T, k.size(2), dtype=torch.bool, device=x.device).tril(
                    diagonal=past_len
                )
        y = F.scaled_dot_product_attention(
            q,
            k,
            v,
            attn_mask=attn_mask,
            dropout_p=self.dropout if self.training else 0.0,
            is_causal=is_causal,
        )
        y = y.transpose(1, 2).contiguous().view(B, T, C)
        return self.resid_dropout(self.c_proj(y)), (k, v)


class MLP(nn.Module):
    def __init__(self, n_embd: int, dropout: float) -> None:
        super().__init__()
        self.c_fc = nn.Linear(n_embd, MLP_EXPANSION * n_embd)
        self.gelu = nn.GELU()
        self.c_proj = nn.Linear(MLP_EXPANSION * n_embd, n_embd)
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: Tensor) -> Tensor:
        return self.dropout(self.c_proj(self.gelu(self.c_fc(x))))


class Block(nn.Module):
    """Pre-LN transformer block; ``causal=False`` for the ViT encoder."""

    def __init__(self, n_embd: int, n_head: int, dropout: float, causal: bool) -> None:
        super().__init__()
        self.ln_1 = nn.LayerNorm(n_embd, eps=LN_EPS)
        self.attn = SelfAttention(n_embd, n_head, dropout, causal)
        self.ln_2 = nn.LayerNorm(n_embd, eps=LN_EPS)
        self.mlp = MLP(n_embd, dropout)

    def forward(
        self,
        x: Tensor,
        past: tuple[Tensor, Tensor] | None = None,
        attn_mask: Tensor | None = None,
    ) -> tuple[Tensor, tuple[Tensor, Tensor]]:
        a, kv = self.attn(self.ln_1(x), past, attn_mask)
        x = x + a
        x = x + self.mlp(self.ln_2(x))
        return x, kv


# ------------------------------------------------------------------------- encoders


class StateEncoder(nn.Module):
    """φ_state: the same MLP on every object, so the model is object-order invariant."""

    def __init__(self, state_dim: int, n_embd: int) -> None:
        super().__init__()
        self.state_dim = state_dim
        self.net = nn.Sequential(nn.Linear(state_dim, n_embd), nn.GELU(), nn.Linear(n_embd, n_embd))

    def forward(self, states: Tensor) -> Tensor:
        """(B, N, >= state_dim) -> (B, N, n_embd). Columns past ``state_dim`` are features
        added after this model was trained (model_host.features appends them), not read."""
        return self.net(states[..., : self.state_dim])


class TokenLearner(nn.Module):
    """K learned spatial attention maps, each pooling the patch tokens into one token.

    As in Ryoo et al. (2021): a small MLP maps each patch token to K logits, a sigmoid
    turns them into spatial weights, and token k is the spatial mean of the weighted
    patch tokens.
    """

    def __init__(self, dim: int, n_tokens: int) -> None:
        super().__init__()
        self.ln = nn.LayerNorm(dim, eps=LN_EPS)
        self.attn_maps = nn.Sequential(
            nn.Linear(dim, TOKENLEARNER_HIDDEN), nn.GELU(), nn.Linear(TOKENLEARNER_HIDDEN, n_tokens)
        )

    def forward(self, x: Tensor) -> Tensor:
        """(B, P, D) patch tokens -> (B, K, D) learned tokens."""
        weights = torch.sigmoid(self.attn_maps(self.ln(x)))  # (B, P, K)
        return torch.einsum("bpk,bpd->bkd", weights, x) / x.size(1)


class ViTEncoder(nn.Module):
    """φ_vit: patchify an RGB frame, a few non-causal blocks, TokenLearner, project."""

    def __init__(self, config: EmbodiedLMConfig) -> None:
        super().__init__()
        self.image_size = config.image_size
        n_patches = (config.image_size // config.patch_size) ** 2
        self.patch_embed = nn.Conv2d(
            3, config.vit_embd, kernel_size=config.patch_size, stride=config.patch_size
        )
        self.pos_embed = nn.Parameter(torch.zeros(1, n_patches, config.vit_embd))
        self.blocks = nn.ModuleList(
            Block(config.vit_embd, config.n_head, config.dropout, causal=False)
            for _ in range(config.vit_layers)
        )
        self.ln_f = nn.LayerNorm(config.vit_embd, eps=LN_EPS)
        self.token_learner = TokenLearner(config.vit_embd, config.n_learned_tokens)
        self.proj = nn.Linear(config.vit_embd, config.n_embd)

    def forward(self, images: Tensor) -> Tensor:
        """(B, 3, H, W) floats in [0, 1] -> (B, K, n_embd)."""
        if images.shape[1:] != (3, self.image_size, self.image_size):
            raise ValueError(
                f"images must be (B, 3, {self.image_size}, {self.image_size}), "
                f"got {tuple(images.shape)}"
            )
        x = self.patch_embed(images * 2.0 - 1.0)  # centre pixels around zero
        x = x.flatten(2).transpose(1, 2) + self.pos_embed  # (B, P, vit_embd)
        for block in self.blocks:
            x, _ = block(x)
        return self.proj(self.token_learner(self.ln_f(x)))


# ---------------------------------------------------------------------------- model


class EmbodiedLM(nn.Module):
    """Decoder-only LM whose input sequence mixes text and encoder embeddings."""

    def __init__(self, config: EmbodiedLMConfig) -> None:
        super().__init__()
        self.config = config
        self.transformer = nn.ModuleDict(
            dict(
                wte=nn.Embedding(config.vocab_size, config.n_embd),
                wpe=nn.Embedding(config.block_size, config.n_embd),
                drop=nn.Dropout(config.dropout),
                h=nn.ModuleList(
                    Block(config.n_embd, config.n_head, config.dropout, causal=True)
                    for _ in range(config.n_layer)
                ),
                ln_f=nn.LayerNorm(config.n_embd, eps=LN_EPS),
            )
        )
        # lm_head is tied to wte: logits = x @ wte.weight.T. Kept as a function rather than
        # a second module so the state_dict has no shared tensors (safetensors refuses them).
        self.phi_state = (
            StateEncoder(config.state_dim, config.n_embd) if config.uses_state else None
        )
        self.phi_vit = ViTEncoder(config) if config.uses_vit else None
        self.phi_text = (
            nn.Sequential(nn.LayerNorm(config.text_dim, eps=LN_EPS),
                          nn.Linear(config.text_dim, config.n_embd))
            if config.text_dim else None
        )  # fmt: skip

        self.apply(self._init_weights)
        for name, p in self.named_parameters():
            if name.endswith("c_proj.weight"):  # GPT-2 scaled residual init
                nn.init.normal_(p, mean=0.0, std=INIT_STD / math.sqrt(2 * config.n_layer))
        if self.phi_vit is not None:
            nn.init.normal_(self.phi_vit.pos_embed, mean=0.0, std=INIT_STD)
        if config.freeze_backbone:
            self.backbone().requires_grad_(False)

    @classmethod
    def from_config(cls, config: EmbodiedLMConfig | dict) -> EmbodiedLM:
        """Build from a config object or its ``asdict`` form (e.g. read from JSON)."""
        if isinstance(config, dict):
            config = EmbodiedLMConfig(**config)
        return cls(config)

    def config_dict(self) -> dict:
        return asdict(self.config)

    @staticmethod
    def _init_weights(module: nn.Module) -> None:
        if isinstance(module, nn.Linear | nn.Conv2d):
            nn.init.normal_(module.weight, mean=0.0, std=INIT_STD)
            if module.bias is not None:
                nn.init.zeros_(module.bias)
        elif isinstance(module, nn.Embedding):
            nn.init.normal_(module.weight, mean=0.0, std=INIT_STD)

    def backbone(self) -> nn.Module:
        """The language model proper (wte/lm_head, wpe, blocks, final LN)."""
        return self.transformer

    def trainable_parameters(self) -> list[nn.Parameter]:
        """Parameters to hand the optimizer (only encoders when the backbone is frozen)."""
        return [p for p in self.parameters() if p.requires_grad]

    def num_params(self, trainable_only: bool = False) -> int:
        params = self.trainable_parameters() if trainable_only else self.parameters()
        return sum(p.numel() for p in params)

    # ---------------------------------------------------------------- embeddings

    def embed(
        self,
        idx: Tensor,
        obs_slots: Tensor,
        states: Tensor | None = None,
        state_mask: Tensor | None = None,
        images: Tensor | None = None,
        text_rows: Tensor | None = None,
        text_states: Tensor | None = None,
    ) -> Tensor:
        """Assemble the (B, T, n_embd) input: wte for text, encoder outputs elsewhere."""
        if idx.shape != obs_slots.shape:
            raise ValueError(f"idx {tuple(idx.shape)} and obs_slots {tuple(obs_slots.shape)}")
        image_pos = obs_slots <= FIRST_IMAGE_SLOT
        # text and object positions both carry their token: at an object slot that is the
        # entity token <obj_j>, so the position says which object it is and what it looks like
        x = self.transformer.wte(torch.where(image_pos, torch.zeros_like(idx), idx))

        state_pos = obs_slots >= 0
        if state_pos.any():
            if self.phi_state is None or states is None:
                raise ValueError("obs_slots reference objects but there is no state encoder/input")
            n_obj = states.size(1)
            if int(obs_slots.max()) >= n_obj:
                raise ValueError(f"obs_slots reference object >= N_obj={n_obj}")
            if state_mask is not None:
                valid = torch.gather(state_mask.bool(), 1, obs_slots.clamp(0, n_obj - 1))
                if bool((state_pos & ~valid).any()):
                    raise ValueError("obs_slots reference an object masked out by state_mask")
            obj = self.phi_state(states.to(x.dtype))  # (B, N, C)
            gathered = self._gather(obj, obs_slots.clamp(0, n_obj - 1))
            x = torch.where(state_pos.unsqueeze(-1), x + gathered, x)

        if image_pos.any():
            if self.phi_vit is None or images is None:
                raise ValueError("obs_slots reference image tokens but there is no ViT/images")
            k_tokens = self.config.n_learned_tokens
            k = FIRST_IMAGE_SLOT - obs_slots  # -2 - k -> k
            if int(k.max()) >= k_tokens:
                raise ValueError(f"obs_slots reference image token >= K={k_tokens}")
            tokens = self.phi_vit(images.to(x.dtype))  # (B, K, C)
            gathered = self._gather(tokens, k.clamp(0, k_tokens - 1))
            x = torch.where(image_pos.unsqueeze(-1), gathered, x)

        if text_rows is not None and bool((text_rows >= 0).any()):
            if self.phi_text is None or text_states is None:
                raise ValueError("text_rows reference text states but there is no text path")
            words = self._gather(self.phi_text(text_states.to(x.dtype)), text_rows.clamp(min=0))
            x = torch.where((text_rows >= 0).unsqueeze(-1), x + words, x)
        return x

    @staticmethod
    def _gather(source: Tensor, index: Tensor) -> Tensor:
        """source (B, N, C), index (B, T) -> (B, T, C) with out[b, t] = source[b, index[b, t]]."""
        return torch.gather(source, 1, index.unsqueeze(-1).expand(-1, -1, source.size(-1)))

    # --------------------------------------------------------------- transformer

    def _decode(
        self, x: Tensor, past: KVCache | None = None, pos_offset: Tensor | None = None
    ) -> tuple[Tensor, KVCache]:
        """Run the causal stack on embeddings x that follow ``past``; return logits, cache.
        ``pos_offset`` (B,) shifts each row's positions (training only: randomised
        positions, so every position embedding is trained and longer prompts than the
        training ones, e.g. more objects, do not land on untrained positions)."""
        past_len = 0 if past is None else past[0][0].size(2)
        T = x.size(1)
        longest = past_len + T + (0 if pos_offset is None else int(pos_offset.max()))
        if longest > self.config.block_size:
            raise ValueError(f"sequence length {longest} > block_size {self.config.block_size}")
        pos = torch.arange(past_len, past_len + T, dtype=torch.long, device=x.device)
        if pos_offset is not None:
            pos = pos[None, :] + pos_offset[:, None]
        x, cache = self._stack(x, pos, past)
        return self._logits(x), cache

    def _stack(
        self, x: Tensor, pos: Tensor, past: KVCache | None, attn_mask: Tensor | None = None
    ) -> tuple[Tensor, KVCache]:
        """Position embeddings, then every block; the hidden states and the new cache."""
        x = self.transformer.drop(x + self.transformer.wpe(pos))
        cache: KVCache = []
        for i, block in enumerate(self.transformer.h):
            x, kv = block(x, None if past is None else past[i], attn_mask)
            cache.append(kv)
        return x, cache

    def _logits(self, x: Tensor) -> Tensor:
        """Final layer norm and the tied LM head."""
        return F.linear(self.transformer.ln_f(x), self.transformer.wte.weight)

    def forward(
        self,
        idx: Tensor,
        obs_slots: Tensor,
        states: Tensor | None = None,
        state_mask: Tensor | None = None,
        images: Tensor | None = None,
        targets: Tensor | None = None,
        loss_mask: Tensor | None = None,
        pos_offset: Tensor | None = None,
        text_rows: Tensor | None = None,
        text_states: Tensor | None = None,
    ) -> tuple[Tensor, Tensor | None]:
        """Return (logits (B, T, V), loss or None).

        ``targets[b, t]`` is the token that should follow position t (already shifted by
        the caller). The loss averages cross-entropy over positions where ``loss_mask`` is
        true and ``targets != IGNORE_INDEX``; without ``loss_mask``, over all non-ignored
        targets.
        """
        x = self.embed(idx, obs_slots, states, state_mask, images, text_rows, text_states)
        logits, _ = self._decode(x, pos_offset=pos_offset)
        if targets is None:
            return logits, None
        keep = targets != IGNORE_INDEX
        if loss_mask is not None:
            keep = keep & loss_mask.bool()
        if not bool(keep.any()):
            return logits, logits.sum() * 0.0  # keeps the graph alive for backward()
        loss = F.cross_entropy(logits[keep].float(), targets[keep])
        return logits, loss

    # ----------------------------------------------------------------- decoding

    @torch.no_grad()
    def generate(
        self,
        idx: Tensor,
        obs_slots: Tensor,
        states: Tensor | None = None,
        state_mask: Tensor | None = None,
        images: Tensor | None = None,
        max_new_tokens: int = 32,
        stop_token: int | None = None,
        prompt_mask: Tensor | None = None,
        text_rows: Tensor | None = None,
        text_states: Tensor | None = None,
    ) -> list[list[int]]:
        """Greedy decoding with a KV cache; returns the new tokens of each example.

        Examples are decoded one at a time (simple and correct for prompts of different
        lengths). ``prompt_mask`` (B, T) bool marks real prompt positions; padding may sit
        on either side and is dropped. The stop token, if produced, is not returned.
        Generation also stops when the sequence reaches ``block_size``.
        """
        was_training = self.training
        self.eval()
        try:
            out: list[list[int]] = []
            for b in range(idx.size(0)):
                keep = slice(None) if prompt_mask is None else prompt_mask[b].bool()
                out.append(
                    self._generate_one(
                        idx[b : b + 1, keep],
                        obs_slots[b : b + 1, keep],
                        None if states is None else states[b : b + 1],
                        None if state_mask is None else state_mask[b : b + 1],
                        None if images is None else images[b : b + 1],
                        max_new_tokens,
                        stop_token,
                        None if text_rows is None else text_rows[b : b + 1, keep],
                        None if text_states is None else text_states[b : b + 1],
                    )
                )
            return out
        finally:
            self.train(was_training)

    def _generate_one(
        self,
        idx: Tensor,
        obs_slots: Tensor,
        states: Tensor | None,
        state_mask: Tensor | None,
        images: Tensor | None,
        max_new_tokens: int,
        stop_token: int | None,
        text_rows: Tensor | None = None,
        text_states: Tensor | None = None,
    ) -> list[int]:
        """One prompt forward pass, then one length-1 step per token on the cache."""
        x = self.embed(idx, obs_slots, states, state_mask, images, text_rows, text_states)
        logits, cache = self._decode(x)
        length = idx.size(1)
        new: list[int] = []
        for _ in range(max_new_tokens):
            token = int(logits[0, -1].argmax())
            if stop_token is not None and token == stop_token:
                break
            new.append(token)
            length += 1
            if length > self.config.block_size or len(new) == max_new_tokens:
                break
            step = torch.tensor([[token]], dtype=torch.long, device=idx.device)
            logits, cache = self._decode(self.transformer.wte(step), cache)
        return new

    # ------------------------------------------------------------ batched decoding

    def _decode_rows(
        self, x: Tensor, pos: Tensor, attn_mask: Tensor, past: KVCache | None = None
    ) -> tuple[Tensor, KVCache]:
        """Like :meth:`_decode`, but each row has its own positions ``pos`` (B, T) and the
        caller's ``attn_mask`` (B, 1, T, past + T); returns the last position's logits."""
        x, cache = self._stack(x, pos, past, attn_mask)
        return self._logits(x[:, -1]), cache

    @torch.no_grad()
    def generate_batch(
        self,
        idx: Tensor,
        obs_slots: Tensor,
        prompt_mask: Tensor,
        states: Tensor | None = None,
        state_mask: Tensor | None = None,
        images: Tensor | None = None,
        max_new_tokens: int = 32,
        stop_token: int | None = None,
        text_rows: Tensor | None = None,
        text_states: Tensor | None = None,
    ) -> list[list[int]]:
        """Greedy decoding of a whole batch at once; the same tokens as :meth:`generate`.

        Prompts are left-padded: ``prompt_mask`` (B, T) is False on the padding, which must
        come first in each row, so every row's next token is at the last column. Padding is
        never attended to (it may only see itself, which keeps its rows finite) and each
        row's positions start at 0 at its first real token, so a row decodes exactly as it
        would alone. A row stops at ``stop_token`` (not returned), after ``max_new_tokens``,
        or when its own length reaches ``block_size``; finished rows leave the batch.
        """
        real = prompt_mask.bool()
        if real.shape != idx.shape:
            raise ValueError(f"prompt_mask {tuple(real.shape)} and idx {tuple(idx.shape)}")
        if not bool(real[:, -1].all()) or bool((real[:, 1:] < real[:, :-1]).any()):
            raise ValueError("prompt_mask must be left-padded: padding first, then the prompt")
        lengths = real.sum(dim=1)
        longest = int(lengths.max())
        if longest > self.config.block_size:
            raise ValueError(f"sequence length {longest} > block_size {self.config.block_size}")
        was_training = self.training
        self.eval()
        try:
            B, T = idx.shape
            device = idx.device
            pos = (real.long().cumsum(dim=1) - 1).clamp(min=0)
            causal = torch.ones(T, T, dtype=torch.bool, device=device).tril()
            itself = torch.eye(T, dtype=torch.bool, device=device)
            mask = (causal & real[:, None, :]) | itself  # (B, T, T): query row, key column
            x = self.embed(idx, obs_slots, states, state_mask, images, text_rows, text_states)
            logits, cache = self._decode_rows(x, pos, mask[:, None], None)

            out: list[list[int]] = [[] for _ in range(B)]
            rows = list(range(B))  # batch rows still decoding, as indices into ``out``
            length = lengths.tolist()  # each active row's real length so far
            key_real = real  # (B_active, S): which cache columns are real tokens
            for _ in range(max_new_tokens):
                tokens = logits.argmax(dim=-1).tolist()
                keep: list[int] = []
                for r, b in enumerate(rows):
                    if stop_token is not None and tokens[r] == stop_token:
                        continue
                    out[b].append(tokens[r])
                    length[r] += 1
                    if length[r] <= self.config.block_size and len(out[b]) < max_new_tokens:
                        keep.append(r)
                if not keep:
                    break
                if len(keep) < len(rows):
                    sel = torch.tensor(keep, dtype=torch.long, device=device)
                    cache = [(k.index_select(0, sel), v.index_select(0, sel)) for k, v in cache]
                    key_real = key_real.index_select(0, sel)
                rows = [rows[r] for r in keep]
                length = [length[r] for r in keep]
                step = torch.tensor([[tokens[r]] for r in keep], dtype=torch.long, device=device)
                step_pos = torch.tensor([[n - 1] for n in length], dtype=torch.long, device=device)
                key_real = torch.cat(
                    [key_real, torch.ones(len(keep), 1, dtype=torch.bool, device=device)], dim=1
                )
                logits, cache = self._decode_rows(
                    self.transformer.wte(step), step_pos, key_real[:, None, None, :], cache
                )
            return out
        finally:
            self.train(was_training)
