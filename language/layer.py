"""One post-LayerNorm BERT layer in nanoGPT's style: the one implementation of
all-MiniLM-L6-v2's layer in the project. The encoder runs its frozen copies of all six
(language.encoder, loaded from the package's weights by ``load_bert``), and the
understanding reader tunes copies of the top ones
(agents.understanding.model), so a tuned top starts exactly where the encoder is.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

LN_EPS = 1e-12  # BERT's


class Block(nn.Module):
    def __init__(self, dim: int, heads: int, ffn: int, dropout: float = 0.0) -> None:
        super().__init__()
        if dim % heads:
            raise ValueError(f"bad heads {heads!r}: must divide dim {dim}")
        self.n_head = heads
        self.qkv = nn.Linear(dim, 3 * dim)  # BERT's query, key and value, fused: one matmul
        self.proj = nn.Linear(dim, dim)
        self.ln_1 = nn.LayerNorm(dim, eps=LN_EPS)
        self.up = nn.Linear(dim, ffn)
        self.down = nn.Linear(ffn, dim)
        self.ln_2 = nn.LayerNorm(dim, eps=LN_EPS)
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, real: torch.Tensor | None) -> torch.Tensor:
        """x (B, L, dim), real (B, L) True at wordpieces and False on padding (None: no
        padding, which skips the attention mask)."""
        b, n, d = x.shape
        q, k, v = (
            t.view(b, n, self.n_head, d // self.n_head).transpose(1, 2)
            for t in self.qkv(x).split(d, dim=-1)
        )
        y = F.scaled_dot_product_attention(
            q, k, v, attn_mask=None if real is None else real[:, None, None, :],
            dropout_p=self.dropout.p if self.training else 0.0,
        )  # fmt: skip
        x = self.ln_1(x + self.dropout(self.proj(y.transpose(1, 2).reshape(b, n, d))))
        return self.ln_2(x + self.dropout(self.down(F.gelu(self.up(x)))))

    @torch.no_grad()
    def copy_from(self, layer: Block) -> None:
        """Start as another Block (a tuned top starts as the encoder's layer)."""
        self.load_state_dict(layer.state_dict())

    @torch.no_grad()
    def load_bert(self, weights: dict[str, torch.Tensor], prefix: str) -> None:
        """Start as the BERT layer stored under ``prefix`` in a transformers state dict
        (``encoder.layer.3.``): its query, key and value fused into one matmul."""

        def get(name: str) -> torch.Tensor:
            key = prefix + name
            if key not in weights:
                raise KeyError(f"no {key!r} in the encoder's weights")
            return weights[key]

        attention = "attention.self."
        self.qkv.weight.copy_(
            torch.cat([get(f"{attention}{n}.weight") for n in ("query", "key", "value")])
        )
        self.qkv.bias.copy_(
            torch.cat([get(f"{attention}{n}.bias") for n in ("query", "key", "value")])
        )
        pairs = ((self.proj, "attention.output.dense"), (self.ln_1, "attention.output.LayerNorm"),
                 (self.up, "intermediate.dense"), (self.down, "output.dense"),
                 (self.ln_2, "output.LayerNorm"))  # fmt: skip
        for mine, theirs in pairs:
            mine.weight.copy_(get(f"{theirs}.weight"))
            mine.bias.copy_(get(f"{theirs}.bias"))

    @torch.no_grad()
    def freeze(self) -> Block:
        """Inference only: no gradients, and each weight stored (in, out), the layout the
        CPU's matmul reads row by row. nn.Linear keeps (out, in); for a message's dozen rows
        the stored layout makes the layer about 1.5x faster, with the same numbers."""
        self.eval()
        for linear in self.modules():
            if isinstance(linear, nn.Linear):
                linear.weight.data = linear.weight.data.t().contiguous().t()
        return self.requires_grad_(False)
