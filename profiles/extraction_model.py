"""The learned extraction (issue 16): what a message does to the profile, read by two small
heads over frozen all-MiniLM-L6-v2 word states.

- class: the states pooled (mean and max, of the words and of the tagger's GRU) -> MLP ->
  one of profiles.statements.CLASSES ("add:placement", "remove:confirmation", "none", …);
- tagger: each word's state -> a projection -> a one-layer BiGRU -> a BIO tag of
  profiles.statements.TAGS, marking the spans the value is read from.

``decode`` turns (class, tags) into the typed operation, reading each span with the same
word lists the rules use (bus.vocab). It is also how the training data's gold operations are
made, so the model and its data mean the same thing by a span. nanoGPT's shape: a config,
one nn.Module, one forward, ``load``/``save`` beside it.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TypeVar

import numpy as np
import torch
from safetensors.torch import load_file, save_file
from torch import nn
from torch.nn import functional as F

from bus import vocab
from bus.preference_values import (
    Careful,
    Confirmation,
    Constraint,
    Favourite,
    FreeText,
    Handedness,
    KeepClear,
    MaxHeight,
    Name,
    NoStackOn,
    NoTouch,
    Placement,
    PreferenceValue,
    Style,
    Subject,
    Target,
    kind_of,
)
from bus.profile_messages import Operation
from profiles.spelling import spelled
from profiles.statements import CLASSES, MATERIALS, OUTSIDE, TAGS

_T = TypeVar("_T")
CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"
CHECKPOINT = Path(__file__).resolve().parent / "extraction_checkpoint"
SAVED_DTYPE = torch.float16  # halves the shipped file; the heads run in float32

NOUN_ROLES = frozenset({"OBJ", "SUBJ"})  # spans that name a thing
MODIFIERS = frozenset({*vocab.COLORS, *vocab.COLOR_ALIASES, *MATERIALS})
_DETERMINERS = frozenset(
    ["the", "a", "an", "my", "our", "your", "that", "this", "those", "these", "his", "her", "their"]
)
_NUMBER_WORDS = {"one": 1, "two": 2, "three": 3, "four": 4, "five": 5}
_FIXED: dict[str, tuple[str, PreferenceValue]] = {
    "hand_left": ("handedness", Handedness(hand="left")),
    "hand_right": ("handedness", Handedness(hand="right")),
    "confirm_always": ("confirmation", Confirmation(policy="always")),
    "confirm_never": ("confirmation", Confirmation(policy="never")),
    "brief": ("style:verbosity", Style(verbosity="brief")),
    "detailed": ("style:verbosity", Style(verbosity="detailed")),
    "formal": ("style:tone", Style(tone="formal")),
    "casual": ("style:tone", Style(tone="casual")),
}
_REMOVE_KEYS = {
    "handedness": ("handedness", "handedness"),
    "confirmation": ("confirmation", "confirmation"),
    "verbosity": ("style", "style:verbosity"),
    "tone": ("style", "style:tone"),
    "name": ("name", "name"),
    "max_height": ("constraint", "constraint:max_height"),
}


@dataclass(frozen=True)
class ExtractionConfig:
    """The heads' sizes and the label inventories they were trained on (a checkpoint
    refuses to load against changed tags or classes instead of answering shifted labels)."""

    layers: tuple[int, ...] = (-1,)  # the encoder layers read, side by side
    dim: int = 384
    hidden: int = 128  # the projection and each GRU direction
    head_hidden: int = 256
    dropout: float = 0.2
    tags: tuple[str, ...] = TAGS
    classes: tuple[str, ...] = CLASSES

    @classmethod
    def from_json(cls, text: str) -> ExtractionConfig:
        raw = json.loads(text)
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()})


@dataclass(frozen=True)
class Reading:
    label: str
    probability: float
    tags: list[str]


class ExtractionModel(nn.Module):
    def __init__(self, config: ExtractionConfig) -> None:
        super().__init__()
        self.config = config
        width, h = config.dim * len(config.layers), config.hidden
        self.project = nn.Sequential(nn.Linear(width, h), nn.GELU(), nn.Dropout(config.dropout))
        self.gru = nn.GRU(h, h, batch_first=True, bidirectional=True)
        self.tag_head = nn.Linear(h + 2 * h, len(config.tags))
        pooled = 2 * width + 2 * (2 * h)
        self.class_head = nn.Sequential(
            nn.Dropout(config.dropout), nn.Linear(pooled, config.head_hidden), nn.GELU(),
            nn.Dropout(config.dropout), nn.Linear(config.head_hidden, len(config.classes)),
        )  # fmt: skip

    def forward(
        self, states: torch.Tensor, mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """states (B, L, width), mask (B, L) True at words -> (class logits (B, C), tag
        logits (B, L, T))."""
        x = self.project(states)
        lengths = mask.sum(1).clamp(min=1).cpu()
        packed = nn.utils.rnn.pack_padded_sequence(x, lengths, batch_first=True,
                                                   enforce_sorted=False)  # fmt: skip
        out, _ = self.gru(packed)
        g, _ = nn.utils.rnn.pad_packed_sequence(out, batch_first=True, total_length=x.shape[1])
        tag_logits = self.tag_head(torch.cat([x, g], dim=-1))
        m = mask[..., None].float()
        n = m.sum(1).clamp(min=1.0)
        both = torch.cat([states, g], dim=-1)
        pooled = torch.cat([(both * m).sum(1) / n, both.masked_fill(m == 0, -1e4).amax(1)], -1)
        return self.class_head(pooled), tag_logits

    def loss(self, states, mask, classes, tags) -> tuple[torch.Tensor, torch.Tensor]:
        class_logits, tag_logits = self(states, mask)
        class_loss = F.cross_entropy(class_logits, classes)
        tag_loss = F.cross_entropy(tag_logits[mask], tags[mask])
        return class_loss, tag_loss

    @torch.no_grad()
    def read(self, states: np.ndarray) -> Reading:
        """One message's word states (n_words, width) -> its class and tags."""
        if len(states) == 0:
            return Reading("none", 1.0, [])
        x = torch.from_numpy(states)[None]
        mask = torch.ones(1, len(states), dtype=torch.bool)
        class_logits, tag_logits = self(x, mask)
        probs = class_logits.softmax(-1)[0]
        best = int(probs.argmax())
        tags = [self.config.tags[int(i)] for i in tag_logits[0].argmax(-1)]
        return Reading(self.config.classes[best], float(probs[best]), tags)

    def save(self, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / CONFIG_FILE).write_text(json.dumps(asdict(self.config), indent=1))
        weights = {k: v.detach().to(SAVED_DTYPE).contiguous() for k, v in self.state_dict().items()}
        save_file(weights, str(folder / WEIGHTS_FILE))

    @classmethod
    def load(cls, folder: Path = CHECKPOINT) -> ExtractionModel:
        config = ExtractionConfig.from_json((folder / CONFIG_FILE).read_text())
        if config.tags != TAGS or config.classes != CLASSES:
            raise ValueError(
                f"checkpoint {folder} was trained on other tags or classes than "
                "profiles.statements has now: retrain it (tabletalk train-extraction)"
            )
        model = cls(config)
        weights = load_file(str(folder / WEIGHTS_FILE))
        model.load_state_dict({k: v.float() for k, v in weights.items()})
        return model.eval()


# --- (class, tags) -> the operation ---------------------------------------------------------


def spans(words: list[str], tags: list[str]) -> dict[str, str]:
    """Each role's first span, its words joined (an I- that opens a span starts one). A
    span that ends on a modifier ("the porcelain | cup, it was …") takes the word after it:
    a thing is named by its noun, never by its colour or material alone."""
    found: dict[str, str] = {}
    role, start = None, 0
    for i, tag in enumerate([*tags, OUTSIDE]):
        prefix, _, tag_role = tag.partition("-")
        if prefix == "I" and tag_role == role:
            continue
        if role is not None and role not in found:
            end = i
            if role in NOUN_ROLES and words[end - 1].lower() in MODIFIERS and end < len(words):
                word = words[end].lower()
                end += tags[end] == OUTSIDE and word.isalpha() and word not in vocab.STOP
            found[role] = " ".join(words[start:end])
        role, start = (tag_role, i) if prefix in ("B", "I") else (None, i)
    return found


def _phrase(text: str) -> str:
    """An object as a constraint names it: its words without articles or possessives."""
    kept = [w for w in text.lower().split() if w not in _DETERMINERS and w.isalnum()]
    return " ".join(kept)


def _target(text: str) -> Target | None:
    low = text.lower()
    ws = low.split()
    for i in range(len(ws) - 1, -1, -1):
        noun = ws[i].rstrip("s") if ws[i] not in vocab.RECEPTACLES else ws[i]
        if noun in vocab.RECEPTACLES:
            colour = ws[i - 1] if i and vocab.find_colors(ws[i - 1]) else ""
            return Target(receptacle=f"{colour} {noun}".strip())
    region = vocab.find_region(low)
    return Target(region=region) if region else None


def _read(reader: Callable[[str], _T | None], text: str, known: Callable[[str], bool]) -> _T | None:
    """What ``reader`` makes of a span with its typos read as the vocabulary words they are
    one letter from ("top lft" -> top_left), or else of the span as written."""
    return reader(spelled(text, known)) or reader(text)


def _favourite_words(said: str) -> list[str]:
    return vocab.find_colors(said) + vocab.find_objects(said) + vocab.find_shapes(said)


def _levels(text: str) -> int | None:
    for word in text.lower().split():
        if word.isdigit() and 0 < int(word) < 100:
            return int(word)
        if word in _NUMBER_WORDS:
            return _NUMBER_WORDS[word]
    return None


def decode(
    words: list[str], label: str, tags: list[str], message: str,
    subject_of: Callable[[str], Subject | None],
    known: Callable[[str], bool] = lambda word: False,
) -> list[Operation]:  # fmt: skip
    """The operation (class, tags) say, or [] when the class is none or a span it needs is
    missing or unreadable. ``subject_of`` reads a placement's subject phrase (the rules'
    word lists, then the encoder's nearest category); ``known`` says which words are real
    words, never read as typos (TextModel.knows)."""
    if label == "none":
        return []
    op, _, slot = label.partition(":")
    found = spans(words, tags)
    source = "correction" if op == "supersede" else "stated"
    key: str | None = None
    kind: str | None = None
    value: PreferenceValue | None = None
    if slot == "free_text":
        key, value = free_key(message), FreeText(text=message)
    elif slot in _FIXED and op != "remove":
        key, value = _FIXED[slot]
    elif op == "remove" and slot in _REMOVE_KEYS:
        kind, key = _REMOVE_KEYS[slot]
    elif slot == "placement":
        subject = _read(subject_of, found["SUBJ"], known) if "SUBJ" in found else None
        if subject is None:
            return []
        key = placement_key(subject)
        if op != "remove":
            target = _read(_target, found["TGT"], known) if "TGT" in found else None
            if target is None:
                return []
            value = Placement(subject=subject, target=target)
        kind = "placement"
    elif slot == "max_height":
        levels = _levels(found.get("NUM", "")) or _levels(message)
        if levels is None:
            return []
        key, value = "constraint:max_height", Constraint(rule=MaxHeight(levels=levels))
    elif slot in ("no_touch", "careful", "no_stack_on"):
        phrase = _phrase(found.get("OBJ", ""))
        if not phrase:
            return []
        key, kind = f"constraint:{slot}:{phrase}", "constraint"
        rule = {"no_touch": NoTouch, "careful": Careful, "no_stack_on": NoStackOn}[slot]
        value = None if op == "remove" else Constraint(rule=rule(object=phrase))
    elif slot == "keep_clear":
        region = _read(vocab.find_region, found.get("REG", ""), known)
        if region is None:
            return []
        key, kind = f"constraint:keep_clear:{region}", "constraint"
        value = None if op == "remove" else Constraint(rule=KeepClear(region=region))
    elif slot == "favourite":
        said = found.get("VAL", "")
        if not _favourite_words(said):
            said = spelled(said, known)
        colors, objects = vocab.find_colors(said), vocab.find_objects(said)
        shapes = [s for s in vocab.find_shapes(said) if s != "block"]
        kind = "favourite"
        if colors and (not objects or re.search(r"\bcolou?rs?\b", message.lower())):
            key, fav = "favourite:color", Favourite(attribute="color", value=colors[0])
        elif objects:
            key, fav = "favourite:object", Favourite(object=objects[0])
        elif shapes:
            key, fav = "favourite:shape", Favourite(attribute="shape", value=shapes[0])
        elif op == "remove":
            key, fav = "favourite:color", None
        else:
            return []
        value = None if op == "remove" else fav
    elif slot == "name":
        said = found.get("NAME", "").split()
        if not said or not said[0].isalpha():
            return []
        key, value = "name", Name(name=said[0][:1].upper() + said[0][1:])
    else:
        return []
    if op == "remove":
        value = None
    kind = kind_of(value) if value is not None else kind
    if kind is None or key is None:
        return []
    return [Operation(op=op, kind=kind, key=key, value=value, words=message, source=source)]


def placement_key(subject: Subject) -> str:
    return "placement:" + ",".join(f"{k}={v}" for k, v in sorted(subject.fields().items()))


def free_key(text: str) -> str:
    """A free-text preference's key: its first content words."""
    return "free_text:" + "-".join(vocab.content_words(text)[:8])[:120]
