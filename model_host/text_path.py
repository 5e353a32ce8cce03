"""The pretrained text path (issue 14): the instruction read by all-MiniLM-L6-v2, not by the
model's own BPE embeddings.

RT-1, VIMA and Octo condition on a frozen pretrained text encoder so that a wording they
were not drilled on still lands near one they were; PaLM-E gets the same from its LLM. Here
the instruction of a prompt (``Human: <instruction> Robot: …`` or ``Q: <question> A:``) is
split into words, each entity token standing as the word "object" and a table point as
"point" for the encoder, and each word becomes one decoder position carrying the encoder's
last-layer state at its first wordpiece (projected into the decoder by the model). An entity
word keeps its entity token and φ_state there as well, so binding a name to an object works
as before; the steps so far and the answer stay in the model's own tokens (they are its
language). The encoder is the process's one (language.encoder.shared_model), frozen; word
states are cached per distinct instruction, so training re-reads a cache and a served
episode encodes its instruction once.
"""

from __future__ import annotations

import re
import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from language.encoder import DIM, shared_model
from model_host.augment import ENTITY_RE
from model_host.points import POINT

TEXT_DIM = DIM  # the encoder's width, what the model's projection reads
TEXT_LAYER = -1  # the encoder's output
CACHE_SIZE = 4096  # distinct instructions kept (~24 KB each; the training data has 2,010)
WORD_RE = re.compile(r"<obj_\d+>|<point>|[\w'-]+|[^\w\s]")
SPOKEN = {"entity": "object", POINT: "point"}  # how the encoder reads the bound tokens
PROMPT_RE = re.compile(r"^(Human: )(.*?)( Robot: .*)$|^(Q: )(.*?)( A:)$", re.DOTALL)


@dataclass(frozen=True)
class Split:
    """A prompt body cut around its instruction: ``before + instruction + after``."""

    before: str
    instruction: str
    after: str


def split_body(body: str) -> Split | None:
    """The body's instruction and what surrounds it; None for a body of neither format."""
    match = PROMPT_RE.match(body)
    if match is None:
        return None
    groups = match.groups()
    before, instruction, after = groups[:3] if groups[0] is not None else groups[3:]
    return Split(before, instruction, after)


def words(instruction: str) -> list[str]:
    """The instruction's words as the decoder lays them out: entity tokens and <point>
    whole, punctuation apart ("Stack <obj_2> on <obj_3>." -> 5 words)."""
    return WORD_RE.findall(instruction)


def spoken(word: str) -> str:
    """A word as the encoder reads it."""
    if ENTITY_RE.fullmatch(word):
        return SPOKEN["entity"]
    return SPOKEN.get(word, word)


_cache: OrderedDict[tuple[str, ...], np.ndarray] = OrderedDict()
_lock = threading.Lock()


def _key(said: list[str]) -> tuple[str, ...]:
    return tuple(spoken(w) for w in said)


def _store(keys: list[tuple[str, ...]], states: list[np.ndarray]) -> None:
    with _lock:
        _cache.update(zip(keys, states, strict=True))
        while len(_cache) > CACHE_SIZE:
            _cache.popitem(last=False)


def word_states(said: list[str]) -> np.ndarray:
    """(len(said), TEXT_DIM) float32: the encoder's state of each word (as ``spoken``), cached
    by the spoken words (relabelled entities read the same)."""
    key = _key(said)
    with _lock:
        hit = _cache.get(key)
        if hit is not None:
            _cache.move_to_end(key)
            return hit
    states = shared_model().token_states([list(key)], (TEXT_LAYER,))[0]
    _store([key], [states])
    return states


def name_states(names: list[str]) -> np.ndarray:
    """(len(names), TEXT_DIM) float32: each object's name ("small red cube") as the encoder
    reads it alone, its words' states averaged. At the object's referral position it puts
    the object's looks in the same space as the instruction's words, so "the red one" can
    be matched to the object whose name says red (issue 14's colour split)."""
    if not names:
        return np.zeros((0, TEXT_DIM), np.float32)
    return np.stack([word_states(words(name)).mean(0) for name in names]).astype(np.float32)


def warm(instructions: list[str]) -> None:
    """Encode many instructions at once (batched: training's first pass over its data)."""
    todo = list(dict.fromkeys(_key(words(i)) for i in instructions))
    with _lock:
        todo = [key for key in todo if key not in _cache and key]
    for start in range(0, len(todo), 256):
        chunk = todo[start : start + 256]
        _store(chunk, shared_model().token_states([list(k) for k in chunk], (TEXT_LAYER,)))
