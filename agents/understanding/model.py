"""The understanding model: three small heads over frozen all-MiniLM-L6-v2 word states.

- intent: the words' states pooled (mean and max) -> MLP -> bus.request_messages.Intent;
- question kind: the same pooled vector -> MLP -> QuestionKind (read when the intent is a
  question);
- tagger: each word's state -> a linear projection -> a one-layer BiGRU -> a BIO tag of
  agents.understanding.tags.TAGS, decoded with Viterbi under the BIO constraint (an I-X
  only continues a B-X or an I-X).

The encoder is not part of this module (language.encoder owns it): the heads read its
states, so training caches the states once and the heads train in minutes. nanoGPT's shape:
a config, one nn.Module, one forward, ``load``/``save`` beside it.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import load_file, save_file
from threadpoolctl import ThreadpoolController
from torch import nn
from torch.nn import functional as F

from agents.understanding.tags import TAGS
from bus.request_messages import INTENTS, QUESTION_KINDS
from language.encoder import WordPieces
from language.layer import Block

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"
MEMBER_GLOB = "member-*.safetensors"  # an ensemble's other sets of heads (Ensemble)
OUTSIDE = "O"
BEGIN, INSIDE = "B-", "I-"
SAVED_DTYPE = torch.float16  # halves the shipped file; the heads run in float32
IMPOSSIBLE = -1e9  # the log-score of a transition the BIO scheme forbids


@dataclass(frozen=True)
class ModelConfig:
    """The heads' sizes and the label inventories they were trained on (so a checkpoint
    refuses to load against a changed tag set instead of answering with shifted labels)."""

    layers: tuple[int, ...] = (-1,)  # the encoder layers read, side by side (-1: its output)
    tune_top: int = 0  # the encoder's top layers copied here and trained (0: all frozen)
    depth: int = 6  # the encoder's layers (all-MiniLM-L6-v2)
    heads: int = 12  # its attention heads, and its feed-forward width below
    ffn: int = 1536
    dim: int = 384  # the width of one layer's state
    tagger_hidden: int = 128  # the projection and each GRU direction
    head_hidden: int = 256  # the intent and question-kind MLPs
    dropout: float = 0.1
    tags: tuple[str, ...] = TAGS
    intents: tuple[str, ...] = INTENTS
    question_kinds: tuple[str, ...] = QUESTION_KINDS

    def __post_init__(self) -> None:
        for name in ("dim", "tagger_hidden", "head_hidden"):
            if getattr(self, name) < 1:
                raise ValueError(f"bad {name} {getattr(self, name)!r}: at least 1")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"bad dropout {self.dropout!r}: within [0, 1)")
        if not self.layers:
            raise ValueError("bad layers (): read at least one encoder layer")
        if OUTSIDE not in self.tags:
            raise ValueError(f"tags {self.tags[:5]}... lack {OUTSIDE!r}")
        if not 0 <= self.tune_top <= self.depth:
            raise ValueError(f"bad tune_top {self.tune_top!r}: within [0, {self.depth}]")
        if self.tune_top and self.layers != (self.frozen_layer, self.depth):
            raise ValueError(
                f"bad layers {self.layers!r} with tune_top {self.tune_top}: a tuned top reads "
                f"({self.frozen_layer}, {self.depth}), the frozen layer under it and its own output"
            )

    @property
    def frozen_layer(self) -> int:
        """The encoder layer a tuned top reads (the encoder's own layers above are not run)."""
        return self.depth - self.tune_top

    @classmethod
    def from_json(cls, text: str) -> ModelConfig:
        raw = json.loads(text)
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()})


@dataclass(frozen=True)
class Prediction:
    """One message as the heads read it."""

    intent: str
    intent_probability: float
    question_kind: str
    tags: list[str]


@dataclass(frozen=True)
class Probabilities:
    """One message as one set of heads scores it, before the choice: what an ensemble
    averages."""

    intent: np.ndarray  # (n_intents,)
    question_kind: np.ndarray  # (n_kinds,)
    tags: np.ndarray  # (n_words, n_tags) log-probabilities


class UnderstandingModel(nn.Module):
    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        self.top = nn.ModuleList(
            Block(config.dim, config.heads, config.ffn, config.dropout)
            for _ in range(config.tune_top)
        )
        h = config.tagger_hidden
        width = config.dim * len(config.layers)
        self.project = nn.Sequential(nn.Linear(width, h), nn.GELU(), nn.Dropout(config.dropout))
        self.gru = nn.GRU(h, h, batch_first=True, bidirectional=True)
        self.tag_head = nn.Linear(h + 2 * h, len(config.tags))
        pooled = 2 * width + 2 * (2 * h)  # mean and max of the states and of the GRU's

        def mlp(n_out: int) -> nn.Sequential:
            return nn.Sequential(
                nn.Dropout(config.dropout), nn.Linear(pooled, config.head_hidden), nn.GELU(),
                nn.Dropout(config.dropout), nn.Linear(config.head_hidden, n_out),
            )  # fmt: skip

        self.intent_head = mlp(len(config.intents))
        self.question_head = mlp(len(config.question_kinds))

    def forward(
        self, states: torch.Tensor, lengths: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """states (B, T, dim) zero-padded, lengths (B,) >= 1 -> intent logits (B, n_intents),
        question-kind logits (B, n_kinds), tag logits (B, T, n_tags)."""
        steps = states.shape[1]
        mask = torch.arange(steps, device=states.device)[None, :] < lengths[:, None]
        projected = self.project(states)
        if bool((lengths == steps).all()):  # no padding (one message): packing is not needed
            recurrent, _ = self.gru(projected)
        else:
            packed = nn.utils.rnn.pack_padded_sequence(
                projected, lengths.cpu(), batch_first=True, enforce_sorted=False
            )
            recurrent, _ = self.gru(packed)
            recurrent, _ = nn.utils.rnn.pad_packed_sequence(
                recurrent, batch_first=True, total_length=steps
            )
        tag_logits = self.tag_head(torch.cat([projected, recurrent], dim=-1))
        pooled = torch.cat([_pool(states, mask), _pool(recurrent, mask)], dim=-1)
        return self.intent_head(pooled), self.question_head(pooled), tag_logits

    def word_features(
        self, pieces: torch.Tensor, real: torch.Tensor, first: torch.Tensor
    ) -> torch.Tensor:
        """A tuned top's input, the frozen layer's wordpiece states (B, L, dim) with ``real``
        (B, L), and each word's first wordpiece ``first`` (B, T; -1 for none or padding) ->
        the words' states (B, T, 2 * dim): the frozen layer's and the top's, side by side."""
        out = pieces
        for block in self.top:
            out = block(out, real)
        index = first.clamp(min=0)[..., None].expand(-1, -1, pieces.shape[-1])
        words = torch.cat([pieces.gather(1, index), out.gather(1, index)], dim=-1)
        return words * (first >= 0)[..., None].to(words.dtype)

    @torch.inference_mode()
    def read_pieces(self, pieces: list[WordPieces], batch: int = 256) -> list[np.ndarray]:
        """Each message's WordPieces (from the encoder's frozen layer) -> its words' states,
        what ``predict`` reads."""
        was_training = self.training
        self.eval()
        out: list[np.ndarray] = []
        for start in range(0, len(pieces), batch):
            chunk = pieces[start : start + batch]
            padded, real, first = pad_pieces(chunk)
            words = self.word_features(padded, real, first).numpy()
            out += [words[i, : len(p.first)] for i, p in enumerate(chunk)]
        self.train(was_training)
        return out

    def word_states(self, inputs: list) -> list[np.ndarray]:
        """What ``predict`` reads, from what understander.encoder_inputs gives: word states,
        or under a tuned top the frozen layer's wordpieces (run through the top first)."""
        return self.read_pieces(inputs) if self.top else inputs

    def predict_inputs(self, inputs: list) -> list[Prediction]:
        """``predict`` on what understander.encoder_inputs gives."""
        return self.predict(self.word_states(inputs))

    def losses(
        self, states: torch.Tensor, lengths: torch.Tensor, intents: torch.Tensor,
        kinds: torch.Tensor, tags: torch.Tensor,
    ) -> dict[str, torch.Tensor]:  # fmt: skip
        """Cross-entropies: intent over all, question kind over questions (kinds -1 elsewhere),
        tags over real words (tags -1 on padding); ``total`` is their sum."""
        intent_logits, kind_logits, tag_logits = self(states, lengths)
        out = {
            "intent": F.cross_entropy(intent_logits, intents),
            "kind": F.cross_entropy(kind_logits, kinds, ignore_index=-1)
            if bool((kinds >= 0).any())
            else intent_logits.new_zeros(()),
            "tags": F.cross_entropy(tag_logits.flatten(0, 1), tags.flatten(), ignore_index=-1),
        }
        out["total"] = out["intent"] + out["kind"] + out["tags"]
        return out

    @torch.inference_mode()
    def probabilities(self, states: list[np.ndarray]) -> list[Probabilities | None]:
        """Each message's word states (n_words, dim) -> its intent and question-kind
        probabilities and its words' tag log-probabilities; None for a message with no
        words."""
        was_training = self.training
        if was_training:  # dropout off while reading (training evaluates on dev each epoch)
            self.eval()
        out: list[Probabilities | None] = [None] * len(states)
        spoken = [i for i, s in enumerate(states) if len(s)]
        if spoken:
            batch, lengths = pad([states[i] for i in spoken])
            intent_logits, kind_logits, tag_logits = self(batch, lengths)
            intent_p = intent_logits.softmax(-1).numpy()
            kind_p = kind_logits.softmax(-1).numpy()
            tag_scores = tag_logits.log_softmax(-1).numpy()
            for row, i in enumerate(spoken):
                out[i] = Probabilities(
                    intent_p[row], kind_p[row], tag_scores[row, : int(lengths[row])]
                )
        if was_training:
            self.train()
        return out

    def predict(self, states: list[np.ndarray]) -> list[Prediction]:
        """Each message's word states (n_words, dim) -> its Prediction; a message with no
        words is intent "unknown" with probability 1 (nothing was said to read)."""
        return predictions(self.config, [self.probabilities(states)], self.transitions())

    def transitions(self) -> tuple[np.ndarray, np.ndarray]:
        if not hasattr(self, "_transitions"):
            self._transitions = bio_transitions(self.config.tags)
        return self._transitions

    def save(self, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / CONFIG_FILE).write_text(json.dumps(asdict(self.config), indent=1) + "\n")
        weights = {k: v.detach().to(SAVED_DTYPE).contiguous() for k, v in self.state_dict().items()}
        save_file(weights, str(folder / WEIGHTS_FILE))

    @classmethod
    def load(cls, folder: Path, weights_file: str = WEIGHTS_FILE) -> UnderstandingModel:
        """The checkpoint in ``folder`` (its ``weights_file``: a member of an ensemble has its
        own); refuses one trained on other labels than today's."""
        config = ModelConfig.from_json((folder / CONFIG_FILE).read_text())
        for name, now in (("tags", TAGS), ("intents", INTENTS), ("question_kinds", QUESTION_KINDS)):
            saved = getattr(config, name)
            if saved != now:
                changed = sorted(set(saved) ^ set(now)) or ["(the order)"]
                raise ValueError(
                    f"checkpoint {folder} was trained on other {name}: differs in {changed[:8]}"
                )
        model = cls(config)
        weights = load_file(str(folder / weights_file))
        model.load_state_dict({k: v.float() for k, v in weights.items()})
        return model.eval()


def predictions(
    config: ModelConfig, scored: list[list[Probabilities | None]],
    transitions: tuple[np.ndarray, np.ndarray],
) -> list[Prediction]:  # fmt: skip
    """Each message's Prediction from one or more heads' Probabilities of it (``scored``:
    one list per set of heads): intent and question-kind probabilities averaged, the tags'
    log-probabilities averaged and decoded with Viterbi under the BIO constraint."""
    out = []
    for each in zip(*scored, strict=True):
        if each[0] is None:
            out.append(Prediction("unknown", 1.0, "other", []))
            continue
        intent = np.mean([p.intent for p in each], axis=0)
        kind = np.mean([p.question_kind for p in each], axis=0)
        tags = np.mean([p.tags for p in each], axis=0)
        best = int(intent.argmax())
        out.append(Prediction(
            intent=config.intents[best],
            intent_probability=float(intent[best]),
            question_kind=config.question_kinds[int(kind.argmax())],
            tags=[config.tags[t] for t in viterbi(tags, *transitions)],
        ))  # fmt: skip
    return out


class Ensemble:
    """Sets of heads trained apart (other seeds) on the same encoder layers, read together.
    Runs of one recipe differ by about a point on the held-out writers; averaging their
    probabilities keeps what they agree on. The checkpoint folder holds the first set
    (WEIGHTS_FILE) and any others as MEMBER_GLOB files, all of one config."""

    def __init__(self, members: list[UnderstandingModel]) -> None:
        if not members:
            raise ValueError("an ensemble needs at least one set of heads")
        for i, m in enumerate(members[1:], 1):
            if m.config != members[0].config:
                raise ValueError(f"member {i} has another config than member 0")
        self.members = members
        self.config = members[0].config
        # heads that read word states are served in numpy (ServingHeads); a tuned top runs
        # in torch, member by member
        self._serving = None if self.config.tune_top else ServingHeads(members)

    @classmethod
    def load(cls, folder: Path) -> Ensemble:
        more = sorted(p.name for p in folder.glob(MEMBER_GLOB))
        return cls([UnderstandingModel.load(folder, f) for f in (WEIGHTS_FILE, *more)])

    def predict_inputs(self, inputs: list) -> list[Prediction]:
        """``UnderstandingModel.predict_inputs``, every member reading the same inputs."""
        if self._serving is not None:
            scored = [self._serving.probabilities(inputs)]
        else:
            scored = [m.probabilities(m.word_states(inputs)) for m in self.members]
        return predictions(self.config, scored, self.members[0].transitions())


class ServingHeads:
    """Trained sets of heads read one message at a time, in numpy: the same arithmetic as
    ``UnderstandingModel.forward`` (float32; GELU exact) over every member at once, each
    weight stacked on a leading member axis. For a dozen words the heads' time is per-call
    overhead, not arithmetic: nn.GRU costs about as much per step as a whole numpy step of
    all the members, so this reads several sets in about the time torch reads one. Its
    matmuls run on one BLAS thread: numpy's OpenBLAS spreads even a message's small products
    over both cores and, on a busy machine, waits for the other (p99 124 ms against 14 ms on
    one thread, measured while four trainings ran). Copies the weights: build it from heads
    that are done training."""

    def __init__(self, members: list[UnderstandingModel]) -> None:
        if any(m.config.tune_top for m in members):
            raise ValueError("ServingHeads reads word states: a tuned top runs in torch")
        self.n = len(members)
        self._blas = ThreadpoolController()

        def stacked(get: Callable[[UnderstandingModel], torch.Tensor]) -> np.ndarray:
            """One weight of every member (M, ...); a matrix as (in, out)."""
            return np.stack([get(m).detach().float().numpy() for m in members])

        def pair(name: Callable[[UnderstandingModel, str], torch.Tensor]) -> tuple[np.ndarray, ...]:
            """A layer's (weight as (in, out), bias as (1, out)) of every member."""
            weight = stacked(lambda m: name(m, "weight").t())
            return weight, stacked(lambda m: name(m, "bias"))[:, None]

        def linear(get: Callable[[UnderstandingModel], nn.Linear]) -> tuple[np.ndarray, ...]:
            return pair(lambda m, part: getattr(get(m), part))

        def gru(kind: str, direction: str) -> tuple[np.ndarray, ...]:  # "ih"/"hh", "_l0"...
            return pair(lambda m, part: getattr(m.gru, f"{part}_{kind}{direction}"))

        self.project = linear(lambda m: m.project[0])
        self.gru = [(*gru("ih", d), *gru("hh", d)) for d in ("_l0", "_l0_reverse")]
        self.tag_head = linear(lambda m: m.tag_head)
        self.mlps = [
            (*linear(lambda m, h=h: getattr(m, h)[1]), *linear(lambda m, h=h: getattr(m, h)[4]))
            for h in ("intent_head", "question_head")
        ]

    def probabilities(self, states: list[np.ndarray]) -> list[Probabilities | None]:
        """``UnderstandingModel.probabilities`` averaged over the members, as ``predictions``
        averages them; None for a message with no words."""
        with self._blas.limit(limits=1, user_api="blas"):
            return [self._one(s.astype(np.float32, copy=False)) if len(s) else None for s in states]

    def _one(self, x: np.ndarray) -> Probabilities:
        w, b = self.project
        projected = _gelu(x @ w + b)  # (M, T, h)
        recurrent = np.concatenate(
            [_gru(projected, *weights, reverse) for weights, reverse in
             zip(self.gru, (False, True), strict=True)], axis=-1
        )  # fmt: skip  # (M, T, 2h)
        w, b = self.tag_head
        tags = _log_softmax(np.concatenate([projected, recurrent], axis=-1) @ w + b).mean(0)
        shared = np.concatenate([x.mean(0), x.max(0)])
        pooled = np.concatenate(
            [np.broadcast_to(shared, (self.n, len(shared))), recurrent.mean(1), recurrent.max(1)],
            axis=-1,
        )[:, None]  # (M, 1, pooled)
        intent, kind = (
            np.exp(_log_softmax(_gelu(pooled @ w1 + b1) @ w2 + b2))[:, 0].mean(0)
            for w1, b1, w2, b2 in self.mlps
        )
        return Probabilities(intent, kind, tags)


def _gru(x: np.ndarray, w_ih: np.ndarray, b_ih: np.ndarray, w_hh: np.ndarray,
         b_hh: np.ndarray, reverse: bool) -> np.ndarray:  # fmt: skip
    """One direction of M GRUs over one message, nn.GRU's equations: x (M, T, in) -> (M, T, h)."""
    members, steps, _ = x.shape
    size = w_hh.shape[1]
    gates_in = x @ w_ih + b_ih  # (M, T, 3h): r, z, n
    h = np.zeros((members, 1, size), np.float32)
    out = np.empty((members, steps, size), np.float32)
    for t in range(steps - 1, -1, -1) if reverse else range(steps):
        i, g = gates_in[:, t : t + 1], h @ w_hh + b_hh
        rz = 1.0 / (1.0 + np.exp(-(i[..., : 2 * size] + g[..., : 2 * size])))
        n = np.tanh(i[..., 2 * size :] + rz[..., :size] * g[..., 2 * size :])
        h = n + rz[..., size:] * (h - n)  # (1 - z) * n + z * h
        out[:, t : t + 1] = h
    return out


def _gelu(x: np.ndarray) -> np.ndarray:
    """nn.GELU (the exact, erf form), on numpy's array without a copy."""
    return F.gelu(torch.from_numpy(np.ascontiguousarray(x))).numpy()


def _log_softmax(x: np.ndarray) -> np.ndarray:
    x = x - x.max(-1, keepdims=True)
    return x - np.log(np.exp(x).sum(-1, keepdims=True))


def _pool(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Masked mean and max over the words: (B, T, D) -> (B, 2D)."""
    m = mask[..., None].to(x.dtype)
    mean = (x * m).sum(1) / m.sum(1).clamp(min=1.0)
    top = x.masked_fill(~mask[..., None], torch.finfo(x.dtype).min).amax(1)
    return torch.cat([mean, top], dim=-1)


def pad_pieces(pieces: list[WordPieces]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """WordPieces -> zero-padded states (B, L, dim), ``real`` (B, L) and ``first`` (B, T),
    -1 past each message's words."""
    longest = max(1, max(len(p.states) for p in pieces))
    words = max(1, max(len(p.first) for p in pieces))
    states = torch.zeros(len(pieces), longest, pieces[0].states.shape[1])
    real = torch.zeros(len(pieces), longest, dtype=torch.bool)
    first = torch.full((len(pieces), words), -1, dtype=torch.long)
    for i, p in enumerate(pieces):
        states[i, : len(p.states)] = torch.from_numpy(np.asarray(p.states, dtype=np.float32))
        real[i, : max(1, len(p.states))] = True  # an empty message attends to its one zero
        first[i, : len(p.first)] = torch.from_numpy(p.first)
    return states, real, first


def pad(states: list[np.ndarray]) -> tuple[torch.Tensor, torch.Tensor]:
    """A list of (n_i, D) arrays -> a zero-padded float32 (B, max n, D) tensor and lengths."""
    lengths = torch.tensor([len(s) for s in states], dtype=torch.long)
    out = torch.zeros(len(states), int(lengths.max()), states[0].shape[1])
    for i, s in enumerate(states):
        out[i, : len(s)] = torch.from_numpy(np.asarray(s, dtype=np.float32))
    return out, lengths


def bio_transitions(tags: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(start, step): log-scores 0 where BIO allows a tag first / after another, IMPOSSIBLE
    where it does not (an I-X first, or after anything but B-X or I-X)."""
    n = len(tags)
    start = np.zeros(n, np.float32)
    step = np.zeros((n, n), np.float32)
    for j, tag in enumerate(tags):
        if tag.startswith(INSIDE):
            role = tag[len(INSIDE) :]
            start[j] = IMPOSSIBLE
            for i, before in enumerate(tags):
                if before not in (BEGIN + role, INSIDE + role):
                    step[i, j] = IMPOSSIBLE
    return start, step


def viterbi(scores: np.ndarray, start: np.ndarray, step: np.ndarray) -> list[int]:
    """The best tag path under the transition log-scores: scores (T, n_tags) log-probs."""
    if len(scores) == 0:
        return []
    best = start + scores[0]
    back = np.zeros(scores.shape, np.int64)
    for t in range(1, len(scores)):
        candidates = best[:, None] + step  # (from, to)
        back[t] = candidates.argmax(0)
        best = candidates.max(0) + scores[t]
    path = [int(best.argmax())]
    for t in range(len(scores) - 1, 0, -1):
        path.append(int(back[t, path[-1]]))
    return path[::-1]
