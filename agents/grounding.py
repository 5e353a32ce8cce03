"""Which object a person means: "the red block", "the blue one", "<obj_2>", "the apple", "it".

A phrase is matched against the live observation by the words it uses (colour, shape,
size, kind, name, category); a phrase that fits several objects is ambiguous and the
assistant asks, never guesses. "left"/"right"/"top"/"bottom" words pick among candidates
("the left one"), so the answer to a clarifying question resolves here too.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field

from agents.references import Matches
from bus import vocab
from bus.sim_messages import ObjectState, Observation

ENTITY_RE = re.compile(r"<obj_(\d+)>")
PRONOUNS = frozenset({"it", "that", "this", "them"})
SIZE_WORDS = {
    "small": "small",
    "little": "small",
    "tiny": "small",
    "large": "large",
    "big": "large",
    "huge": "large",
}
BLOCK_NOUNS = frozenset({"block", "blocks", "brick", "bricks"})
ANY_NOUNS = frozenset({"one", "ones", "thing", "things", "object", "objects", "item", "items"})
# "the left one" among candidates: (axis, sign) to take the extreme of
PICKERS: dict[str, tuple[int, int]] = {
    "left": (0, -1),
    "leftmost": (0, -1),
    "right": (0, 1),
    "rightmost": (0, 1),
    "top": (1, 1),
    "upper": (1, 1),
    "back": (1, 1),
    "bottom": (1, -1),
    "lower": (1, -1),
    "front": (1, -1),
}
ORDINALS = {"first": 0, "second": 1, "third": 2, "fourth": 3, "last": -1}


@dataclass(frozen=True)
class Grounding(Matches):
    """What a phrase refers to: exactly one object, several (ambiguous) or none."""

    phrase: str
    matches: tuple[ObjectState, ...] = ()
    words: tuple[str, ...] = ()  # the describing words that were understood


@dataclass
class Wanted:
    """The attributes a phrase asks for; empty fields match anything."""

    color: str = ""
    shape: str = ""
    size: str = ""
    kind: str = ""  # block | object | receptacle
    name_words: list[str] = field(default_factory=list)
    category: str = ""
    picker: str = ""
    ordinal: int | None = None

    def described(self) -> bool:
        return bool(
            self.color or self.shape or self.size or self.kind or self.name_words or self.category
        )

    def fits(self, o: ObjectState) -> bool:
        if self.color and o.color != self.color:
            return False
        if self.shape and o.shape != self.shape:
            return False
        if self.size and o.size != self.size:
            return False
        if self.kind and o.kind != self.kind:
            return False
        if self.category and o.category != self.category:
            return False
        name = o.name.lower()
        return all(re.search(rf"\b{re.escape(w)}", name) for w in self.name_words)


def describe(o: ObjectState) -> str:
    """How the assistant names an object to a person: "the red cube (<obj_1>)"."""
    if o.kind == "block":
        size = "big " if o.size == "large" else ""
        return f"the {size}{o.color} {o.shape} ({o.entity})"
    if o.kind == "receptacle":
        return f"the {o.color} {o.shape} ({o.entity})"
    return f"the {o.name} ({o.entity})"


def listed(objects: Sequence[ObjectState], last: str = "and") -> str:
    """ "the red cube (<obj_1>), the blue cube (<obj_2>) and the bowl (<obj_3>)"."""
    names = [describe(o) for o in objects]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + f" {last} {names[-1]}"


def _names(obs: Observation) -> set[str]:
    words: set[str] = set()
    for o in obs.objects:
        words.update(re.findall(r"[a-z]+", o.name.lower()))
    return words


def wanted(phrase: str, obs: Observation) -> Wanted:
    """Read the describing words of ``phrase`` (object names are taken from the scene)."""
    low = phrase.lower()
    w = Wanted()
    colors = vocab.find_colors(low)
    w.color = colors[0] if colors else ""
    known_names = _names(obs) | {n for name in vocab.OBJECTS for n in name.split()}
    for word in re.findall(r"[a-z]+", low):
        shape = vocab.SHAPE_ALIASES.get(word, word)
        if word in BLOCK_NOUNS:
            w.kind = "block"
        elif shape in vocab.SHAPES and shape != "block":
            w.shape = shape
        elif word in ("bin", "bins", "tray", "trays"):
            w.shape = word.rstrip("s")
            w.kind = "receptacle"
        elif word in SIZE_WORDS:
            w.size = SIZE_WORDS[word]
        elif word in PICKERS and not w.picker:
            w.picker = word
        elif word in ORDINALS:
            w.ordinal = ORDINALS[word]
        elif word in known_names and word != w.color:
            w.name_words.append(word)
    fruit_named = any(o.name.lower() == w.color for o in obs.objects if o.kind == "object")
    if w.color and fruit_named and not (w.kind or w.shape):  # "the orange" is the fruit
        w.name_words, w.color = [w.color], ""
    categories = vocab.find_categories(low)
    if categories and not w.name_words:
        w.category = categories[0]
    return w


def _pick(matches: list[ObjectState], w: Wanted) -> list[ObjectState]:
    if len(matches) > 1 and w.picker:
        axis, sign = PICKERS[w.picker]
        return [max(matches, key=lambda o: sign * o.position[axis])]
    if len(matches) > 1 and w.ordinal is not None:
        ordered = sorted(matches, key=lambda o: o.position[0])  # left to right
        if -len(ordered) <= w.ordinal < len(ordered):
            return [ordered[w.ordinal]]
    return matches


def ground(
    phrase: str,
    obs: Observation,
    last: int | None = None,
    among: list[ObjectState] | None = None,
) -> Grounding:
    """The objects ``phrase`` can mean in ``obs`` (or only ``among``, when answering a
    clarifying question). ``last`` is the object "it" refers to."""
    pool = list(among) if among is not None else list(obs.objects)
    ids = [int(m) for m in ENTITY_RE.findall(phrase)]
    if ids:
        return Grounding(phrase, tuple(o for o in pool if o.id == ids[0]), ("entity",))
    words = set(re.findall(r"[a-z]+", phrase.lower()))
    w = wanted(phrase, obs)
    if not w.described() and words & PRONOUNS and last is not None:
        return Grounding(phrase, tuple(o for o in pool if o.id == last), ("it",))
    if not w.described():
        if among is not None and (w.picker or w.ordinal is not None):
            return Grounding(phrase, tuple(_pick(pool, w)), (w.picker or "ordinal",))
        if among is None or not words & ANY_NOUNS:
            return Grounding(phrase)
    matches = [o for o in pool if w.fits(o)]
    said = tuple(x for x in (w.size, w.color, w.shape, w.kind, *w.name_words, w.category) if x)
    return Grounding(phrase, tuple(_pick(matches, w)), said)
