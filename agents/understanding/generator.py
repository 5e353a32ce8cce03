"""Generated utterances with their gold tags and Request, the understanding model's
training data (issue 13).

Templates are data (data/templates.json), grouped into families: a family is one way of
saying something, and a whole family goes to one split (:func:`split_of`), so the test split
measures wordings the model never trained or was tuned on. A template is a string of:

- plain words (tag O) and ``(a|b|)`` choices of plain words;
- ``{ROLE}`` slots filled from the lexicon's synonym sets, ``{ROLE=a|b}`` slots with the
  template's own words; roles are ``V.<verb>``, ``REGION``, ``PERSON``, ``CLAUSE[:kind]``,
  ``DEG`` (a degree: "a bit"), ``THEN``, ``POLITE``, ``HEDGE``, ``GREET``;
- object slots ``{SUBJ:kind[/det]}``, ``{DEST:...}``, ``{QOBJ:...}`` (kinds in
  ``_OBJECT_KINDS``, det "the", "a" or "none"; ``relref`` adds "left of the cube" to it),
  ``{REF[:kind]}`` a relation describing the object before it, ``{TREL[:kind]}`` a relation
  as the target, ``{FRONT:kind}`` an object said first that the next pronoun stands for.

A family's ``verb`` is the action's verb where an object is said with no verb before it
("red on blue": stack); an object after an action whose verb was said shares that verb.
The labels follow data/PEOPLE.md, the guide the people's utterances are labelled by.

Each slot fills words, tags and its part of the gold Request together, so the decoder
(decode.py) reading the gold tags back must give the same Request: the tests check it. Noise
(greetings, politeness, fillers, hedges, missing articles, typos, casing, punctuation) is
added with the seeded generator; a typo is kept only where it does not change what a span
says.
"""

from __future__ import annotations

import hashlib
import random
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Literal

import msgspec

from agents.understanding.decode import PARTICLES, asks_farthest, partway
from agents.understanding.lexicon import AMBIGUOUS_COLOR_NAME, lexicon, normalise, verb_forms
from agents.understanding.tags import join_words, words
from bus.request_messages import (
    Action,
    Clause,
    ObjectRef,
    Question,
    Relation,
    Request,
    Target,
)
from language.spelling import KEYBOARD_NEIGHBOURS

TEMPLATES_PATH = Path(__file__).parent / "data" / "templates.json"
Split = Literal["train", "dev", "test"]
ACTION_INTENTS = frozenset({"instruction", "preference", "correction"})

P_GREETING = 0.08  # a leading "hey," before any message but a greeting
P_POLITE_PREFIX = 0.25  # "could you" before an instruction that starts with its verb
P_POLITE_SUFFIX = 0.12
P_QUESTION_OPENER = 0.06  # "quick question," before a question
P_HEDGE = 0.15  # "I think" before a preference or correction
P_FILLER = 0.03  # "um" before a slot
P_DROP_ARTICLE = 0.12
P_TYPO = 0.025  # per word of at least TYPO_MIN_LENGTH letters
TYPO_MIN_LENGTH = 4
P_CAPITALISE = 0.5
P_SHOUT = 0.02
P_END_PUNCT = 0.6
P_SIZE = 0.2
P_COLOR = 0.8
P_HOUSEHOLD_COLOR = 0.1
MIN_GROUP_FOR_DEV = 4  # smaller groups give dev nothing, so train keeps two families
ENTITY_IDS = 12  # "object 0" .. "object 11"
MAX_ATTEMPTS_PER_EXAMPLE = 20  # distinct texts: tries before generate() gives up

NO_SPACE_BEFORE = frozenset({",", ".", "?", "!", ":", "-", "_", ">"})  # as typed: "corner,"
NO_SPACE_AFTER = frozenset({"-", "_", "<"})  # "top-left", "<obj_2>"


class Family(msgspec.Struct, forbid_unknown_fields=True):
    """One way of saying something; ``group`` is what it says (families of a group are
    spread over the splits); ``verb`` is the action's verb when no verb word is said.
    ``train_only``: written after the split was fixed by an author shown only the train
    families, so it trains and leaves the held-out dev and test families as they were."""

    id: str
    group: str
    intent: str
    templates: list[str]
    question: str | None = None
    verb: str | None = None
    train_only: bool = False


class TemplateFile(msgspec.Struct, forbid_unknown_fields=True):
    families: list[Family]


class Example(msgspec.Struct, forbid_unknown_fields=True):
    text: str
    words: list[str]
    tags: list[str]
    intent: str
    question_kind: str | None
    request: Request
    template: str  # "<family id>/<index>"
    family: str


@cache
def families() -> tuple[Family, ...]:
    loaded = msgspec.json.decode(TEMPLATES_PATH.read_bytes(), type=TemplateFile).families
    ids = [f.id for f in loaded]
    duplicates = {i for i in ids if ids.count(i) > 1}
    if duplicates:
        raise ValueError(f"{TEMPLATES_PATH}: duplicate family ids {sorted(duplicates)}")
    return tuple(loaded)


def _stable_hash(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


@cache
def family_splits() -> dict[str, Split]:
    """Within each group, families ordered by a hash of their id: the first goes to test
    (groups of two or more), the second to dev (groups of MIN_GROUP_FOR_DEV or more), the
    rest to train, so every group keeps at least two families to train on where it can.
    A ``train_only`` family trains and takes no part in that order."""
    groups: dict[str, list[str]] = {}
    splits: dict[str, Split] = {}
    for fam in families():
        if fam.train_only:
            splits[fam.id] = "train"
        else:
            groups.setdefault(fam.group, []).append(fam.id)
    for ids in groups.values():
        ordered = sorted(ids, key=_stable_hash)
        for i, fid in enumerate(ordered):
            if i == 0 and len(ordered) >= 2:
                splits[fid] = "test"
            elif i == 1 and len(ordered) >= MIN_GROUP_FOR_DEV:
                splits[fid] = "dev"
            else:
                splits[fid] = "train"
    return splits


def split_of(example: Example) -> Split:
    return family_splits()[example.family]


def split_report() -> dict[str, dict[str, int]]:
    """How many families and templates each split holds."""
    report = {s: {"families": 0, "templates": 0} for s in ("train", "dev", "test")}
    for fam in families():
        entry = report[family_splits()[fam.id]]
        entry["families"] += 1
        entry["templates"] += len(fam.templates)
    return report


_ASKS_ITSELF = re.compile(
    r"[=|](i|i'd|can|could|may)\b"
)  # "{V.give=can i have}": no "please" before
_TOKEN_RE = re.compile(r"\{[^}]+\}|\([^)]*\)|[^\s{(]+")


@cache
def _parsed(template: str) -> tuple[str, ...]:
    tokens = tuple(_TOKEN_RE.findall(template))
    if re.sub(r"\s+", "", "".join(tokens)) != re.sub(r"\s+", "", template):
        raise ValueError(f"template {template!r} does not parse into words and slots")
    return tokens


# ---------------------------------------------------------------- building one example


@dataclass
class _ActionGold:
    verb: str
    start: int
    end: int
    subject: ObjectRef | None = None
    target: Target | None = None
    implied: bool = False  # no verb said: the family's (decode reads it off the target)
    a_little: bool = False  # a {DEG} was said with it


@dataclass
class _Builder:
    rng: random.Random
    family: Family
    ws: list[str] = field(default_factory=list)
    tags: list[str] = field(default_factory=list)
    actions: list[_ActionGold] = field(default_factory=list)
    clauses: list[Clause] = field(default_factory=list)
    question_object: ObjectRef | None = None
    question_span: tuple[int, int] = (0, 0)  # where its words are
    last_object: ObjectRef | None = None  # what a {REF} relation describes
    last_start: int = 0  # where its words begin
    fronted: ObjectRef | None = None  # {FRONT}: the subject the next pronoun stands for
    template_start: int = 0  # where the template's words begin, after a greeting
    gerund_next_verb: bool = False

    # words ----------------------------------------------------------------
    def plain(self, text: str, typos: bool = True) -> None:
        for w in words(text):
            self.ws.append(self._typo(w) if typos else w)
            self.tags.append("O")

    def tagged(self, role: str, phrase: list[str]) -> tuple[int, int]:
        start = len(self.ws)
        for i, w in enumerate(phrase):
            self.ws.append(w)
            self.tags.append(("B-" if i == 0 else "I-") + role)
        return start, len(self.ws)

    def _typo(self, word: str) -> str:
        if len(word) < TYPO_MIN_LENGTH or not word.isalpha() or self.rng.random() >= P_TYPO:
            return word
        chars = list(word)
        i = self.rng.randrange(len(chars) - 1)
        edit = self.rng.randrange(4)
        if edit == 0:
            del chars[i]
        elif edit == 1:
            chars[i], chars[i + 1] = chars[i + 1], chars[i]
        elif edit == 2:
            chars.insert(i, chars[i])
        else:
            chars[i] = self.rng.choice(KEYBOARD_NEIGHBOURS.get(chars[i], chars[i]))
        return "".join(chars)

    def typoed_span(self, role: str, phrase: list[str]) -> list[str]:
        """``phrase`` with seeded typos that leave what the span says unchanged."""
        noisy = [self._typo(w) for w in phrase]
        if noisy == phrase:
            return phrase
        clean, read = normalise(role, phrase), normalise(role, noisy)
        if isinstance(clean, ObjectRef) and isinstance(read, ObjectRef):
            read.said = clean.said
        return noisy if clean == read else phrase

    # actions -------------------------------------------------------------
    def current(self, start: int, new: bool = False) -> _ActionGold:
        """The action an object slot belongs to; ``new`` opens another, with the verb of
        the one before when that one's verb was said ("X in the bin and Y in the tray"),
        else the family's implied verb."""
        if new or not self.actions:
            before = self.actions[-1] if self.actions else None
            if before is not None and not before.implied:
                self.actions.append(_ActionGold(verb=before.verb, start=start, end=start))
            elif self.family.intent not in ACTION_INTENTS:  # an undo's words: dropped
                self.actions.append(_ActionGold(verb="place", start=start, end=start))
            elif self.family.verb is None:
                raise ValueError(
                    f"family {self.family.id!r}: an object slot with no verb before it needs "
                    "the family's 'verb'"
                )
            else:
                verb = self.family.verb
                self.actions.append(_ActionGold(verb=verb, start=start, end=start, implied=True))
        return self.actions[-1]

    def attach_target(self, target: Target, start: int, end: int) -> None:
        action = self.current(start)
        action.target = target
        action.end = end


def _choose(rng: random.Random, options: list[str]) -> str:
    return options[rng.randrange(len(options))]


def _article(rng: random.Random, det: str, first_word: str) -> list[str]:
    if det == "the":
        return [] if rng.random() < P_DROP_ARTICLE else ["the"]
    if det == "a":
        return ["an" if first_word[0] in "aeiou" else "a"]
    return [] if det == "none" else [det]


# Object descriptions: each returns (words, gold ObjectRef without said).
ObjectMaker = Callable[[random.Random, str, str], tuple[list[str], ObjectRef]]


def _pick_value(rng: random.Random, table: dict[str, list[str]]) -> tuple[str, str]:
    value = _choose(rng, sorted(table))
    return value, _choose(rng, table[value])


def _block(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    lex = lexicon()
    size = color = None
    body: list[str] = []
    if rng.random() < P_SIZE:
        size, word = _pick_value(rng, lex.sizes)
        body += words(word)
    shape, shape_word = _pick_value(rng, lex.shapes)
    if rng.random() < P_COLOR or shape == "block":
        color, word = _pick_value(rng, lex.colors)
        body += words(word)
    body += words(shape_word)
    ref = ObjectRef(color=color, shape=shape, size=size)  # type: ignore[arg-type]
    return _article(rng, det, body[0]) + body, ref


def _one(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    lex = lexicon()
    body: list[str] = []
    size = None
    if rng.random() < P_SIZE:
        size, word = _pick_value(rng, lex.sizes)
        body += words(word)
    color, word = _pick_value(rng, lex.colors)
    body += [*words(word), "one"]
    return _article(rng, det, body[0]) + body, ObjectRef(color=color, size=size)  # type: ignore[arg-type]


def _household(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    lex = lexicon()
    name, word = _pick_value(rng, lex.names)
    if role == "DEST" and name in lex.receptacles:
        return _household(rng, det, role)  # a bowl where things go is a receptacle
    body = words(word)
    color = None
    if rng.random() < P_HOUSEHOLD_COLOR:
        color, cword = _pick_value(rng, lex.colors)
        body = [*words(cword), *body]
    return _article(rng, det, body[0]) + body, ObjectRef(color=color, name=name)


def _category(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    category, word = _pick_value(rng, lexicon().categories)
    body = words(word)
    return _article(rng, det, body[0]) + body, ObjectRef(category=category)


def _receptacle(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    lex = lexicon()
    receptacle, word = _pick_value(rng, lex.receptacles)
    body = words(word)
    color = None
    if rng.random() < P_HOUSEHOLD_COLOR:
        color, cword = _pick_value(rng, lex.colors)
        body = [*words(cword), *body]
    ref = ObjectRef(color=color, receptacle=receptacle)  # a bowl too, wherever it is said
    return _article(rng, det, body[0]) + body, ref


def _every(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    lex = lexicon()
    roll = rng.random()
    if roll < 0.12:
        return words(_choose(rng, lex.everything)), ObjectRef(every=True)
    if roll < 0.25:
        color, word = _pick_value(rng, lex.color_plurals)
        lead = words(_choose(rng, ["", "the", "all the", "all"]))
        return [*lead, *words(word)], ObjectRef(color=color, every=True)
    quantifier = words(_choose(rng, [*lex.quantifiers, "the", ""]))
    color = None
    body: list[str] = []
    if rng.random() < 0.6:
        color, word = _pick_value(rng, lex.colors)
        body += words(word)
    kind = rng.random()
    fields: dict[str, object] = {}
    if kind < 0.5 or (color is None and kind < 0.6):
        shape, word = _pick_value(rng, lex.shape_plurals)
        fields["shape"] = shape
    elif kind < 0.7:
        category, word = _pick_value(rng, lex.category_plurals)
        fields["category"] = category
    elif kind < 0.85:
        name, word = _pick_value(rng, lex.name_plurals)
        fields["name"] = name
    else:
        word = _choose(rng, lex.noun_plurals)
    if quantifier in (["every"], ["each"], ["every", "single"]):
        quantifier = ["all", "the"]  # "every" takes a singular noun
    body += words(word)
    return [*quantifier, *body], ObjectRef(color=color, every=True, **fields)  # type: ignore[arg-type]


def _pronoun(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    lex = lexicon()
    if rng.random() < 0.15:
        return words(_choose(rng, lex.plural_pronouns)), ObjectRef(pronoun="it", every=True)
    pronoun, word = _pick_value(rng, lex.pronouns)
    return words(word), ObjectRef(pronoun=pronoun)  # type: ignore[arg-type]


def _it(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    return ["it"], ObjectRef(pronoun="it")


def _described_noun(
    rng: random.Random, p_color: float, p_shape: float
) -> tuple[str | None, str | None, list[str], list[str]]:
    """A colour word (with p_color), a shape word (with p_shape, else "one") and the
    article, for a reference an ordinal or superlative then picks among: (colour, shape,
    noun words, article words)."""
    lex = lexicon()
    color = shape = None
    noun_words: list[str] = []
    if rng.random() < p_color:
        color, word = _pick_value(rng, lex.colors)
        noun_words += words(word)
    if rng.random() < p_shape:
        shape, word = _pick_value(rng, lex.shapes)
        noun_words += words(word)
    else:
        noun_words.append("one")
    article = ["the"] if rng.random() > P_DROP_ARTICLE else []
    return color, shape, noun_words, article


def _ordinal(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    lex = lexicon()
    color, shape, noun_words, article = _described_noun(rng, p_color=0.5, p_shape=0.7)
    if rng.random() < 0.35:
        axis, word = _pick_value(rng, lex.extremes)
        if " " in word:  # "the block on the left"
            body = [*article, *noun_words, *words(word)]
        else:  # "the leftmost block"
            body = [*article, word, *noun_words]
        return body, ObjectRef(color=color, shape=shape, ordinal=1, ordinal_axis=axis)  # type: ignore[arg-type]
    value, word = _pick_value(rng, lex.ordinals)
    body = [*article, *words(word), *noun_words]
    axis = "none"
    if value != "-1" and rng.random() < 0.8:
        axis, aword = _pick_value(rng, lex.ordinal_axes)
        body += words(aword)
    ref = ObjectRef(color=color, shape=shape, ordinal=int(value), ordinal_axis=axis)  # type: ignore[arg-type]
    return body, ref


def _superlative(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    lex = lexicon()
    superlative, word = _pick_value(rng, lex.superlatives)
    color, shape, noun_words, article = _described_noun(rng, p_color=0.4, p_shape=0.75)
    if superlative in ("biggest", "smallest") or (" " not in word and rng.random() < 0.5):
        body = [*article, word, *noun_words]  # "the biggest red block", "the nearest cube"
    else:
        body = [*article, *noun_words, *words(word)]  # "the cube closest to me"
    return body, ObjectRef(color=color, shape=shape, superlative=superlative)  # type: ignore[arg-type]


def _thing(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    roll = rng.random()
    maker = _block if roll < 0.55 else _one if roll < 0.7 else _household
    return maker(rng, det, role)


def _reference(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    roll = rng.random()
    maker = (
        _block if roll < 0.3 else _one if roll < 0.4 else _household if roll < 0.55
        else _ordinal if roll < 0.7 else _superlative if roll < 0.85 else _pronoun
    )  # fmt: skip
    return maker(rng, det, role)


def _anchor(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    roll = rng.random()
    maker = (
        _block
        if roll < 0.45
        else _one
        if roll < 0.6
        else _household
        if roll < 0.85
        else _receptacle
    )
    return maker(rng, det, role)


def _plural(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    """A bare plural, no quantifier: "red blocks", "apples", "toys"."""
    lex = lexicon()
    color = None
    body: list[str] = []
    roll = rng.random()
    fields: dict[str, object] = {}
    if roll < 0.55:
        if rng.random() < 0.6:
            color, word = _pick_value(rng, lex.colors)
            body += words(word)
        shape, word = _pick_value(rng, lex.shape_plurals)
        fields["shape"] = shape
    elif roll < 0.7:
        category, word = _pick_value(rng, lex.category_plurals)
        fields["category"] = category
    elif roll < 0.85:
        name, word = _pick_value(rng, lex.name_plurals)
        fields["name"] = name
    else:
        color, cword = _pick_value(rng, lex.colors)
        body += words(cword)
        word = _choose(rng, lex.noun_plurals)
    body += words(word)
    lead = ["the"] if det == "the" and rng.random() < 0.3 else []
    return [*lead, *body], ObjectRef(color=color, every=True, **fields)  # type: ignore[arg-type]


def _shape(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    """A block named by shape (and maybe size) alone, or a household object: what a colour
    question asks about ("the bar", "the bar on the left")."""
    lex = lexicon()
    if rng.random() < 0.3:
        ref_words, ref = _household(rng, det, role)
        return ref_words, ref
    if rng.random() < 0.35:
        axis, word = _pick_value(rng, lex.extremes)
        shape, sword = _pick_value(rng, lex.shapes)
        body = (["the", *words(sword), *words(word)] if " " in word
                else ["the", word, *words(sword)])  # fmt: skip
        return body, ObjectRef(shape=shape, ordinal=1, ordinal_axis=axis)  # type: ignore[arg-type]
    size = None
    body = []
    if rng.random() < P_SIZE:
        size, word = _pick_value(rng, lex.sizes)
        body += words(word)
    shape, sword = _pick_value(rng, lex.shapes)
    body += words(sword)
    return _article(rng, det, body[0]) + body, ObjectRef(shape=shape, size=size)  # type: ignore[arg-type]


def _which(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    """What "which ... is ..." asks for: "block is closest to me", "one is the biggest"."""
    lex = lexicon()
    color = shape = None
    body: list[str] = []
    if rng.random() < 0.3:
        color, cword = _pick_value(rng, lex.colors)
        body += words(cword)
    if rng.random() < 0.8:
        shape, sword = _pick_value(rng, lex.shapes)
        body += words(sword)
    else:
        body.append("one")
    superlative, word = _pick_value(rng, lex.superlatives)
    verb = ["is"] if rng.random() < 0.8 else ["is", "the"]
    if superlative in ("biggest", "smallest"):
        verb = ["is", "the"]
    body += [*verb, *words(word)]
    return body, ObjectRef(color=color, shape=shape, superlative=superlative)  # type: ignore[arg-type]


def _entity(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    """An object named by the id the app shows: "object 2", "<obj_2>"."""
    entity = rng.randrange(ENTITY_IDS)
    word = _choose(rng, lexicon().entity_words)
    said = f"<obj_{entity}>" if rng.random() < 0.4 else f"{word} {entity}"
    return words(said), ObjectRef(entity=entity)


def _favourite(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    lex = lexicon()
    shape = None
    noun = "one"
    if rng.random() < 0.6:
        shape, noun = _pick_value(rng, lex.shapes)
    body = ["my", _choose(rng, lex.favourite), *words(noun)]
    return body, ObjectRef(favourite=True, shape=shape)


def _color(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    """A colour alone names the object: "red on blue" (not orange: alone, that is the fruit)."""
    colors = {c: ws for c, ws in lexicon().colors.items() if c != AMBIGUOUS_COLOR_NAME}
    color, word = _pick_value(rng, colors)
    body = words(word)
    return _article(rng, det, body[0]) + body, ObjectRef(color=color)


def _stuff(rng: random.Random, det: str, role: str) -> tuple[list[str], ObjectRef]:
    """A plural noun alone: "things", "objects" (every)."""
    body = words(_choose(rng, lexicon().noun_plurals))
    return _article(rng, det, body[0]) + body, ObjectRef(every=True)


_OBJECT_KINDS: dict[str, ObjectMaker] = {
    "color": _color,
    "stuff": _stuff,
    "entity": _entity,
    "favourite": _favourite,
    "plural": _plural,
    "shape": _shape,
    "which": _which,
    "block": _block,
    "one": _one,
    "household": _household,
    "category": _category,
    "rcpt": _receptacle,
    "every": _every,
    "pron": _pronoun,
    "it": _it,
    "ordinal": _ordinal,
    "superl": _superlative,
    "thing": _thing,
    "ref": _reference,
    "anchor": _anchor,
}
REFERENCE_RELATIONS = ("left_of", "right_of", "behind", "in_front_of", "next_to", "on", "under")
TARGET_RELATIONS = ("left_of", "right_of", "behind", "in_front_of", "next_to", "between")


def _object_span(b: _Builder, role: str, kind: str, det: str) -> tuple[ObjectRef, int, int]:
    """Fill an object slot: its words, tags and gold description; ``relref`` kinds add a
    relation ("the cube next to the bowl") that describes it."""
    base, _, rel = kind.partition("+")
    if base == "relref":
        base, rel = "thing", "rel"
    if base not in _OBJECT_KINDS:
        raise ValueError(
            f"object kind {base!r} in family {b.family.id!r}; known: {sorted(_OBJECT_KINDS)}"
        )
    phrase, ref = _OBJECT_KINDS[base](b.rng, det, role)
    phrase = b.typoed_span(role, phrase)
    start, end = b.tagged(role, phrase)
    ref.said = join_words(phrase)
    b.last_object, b.last_start = ref, start
    if rel:
        relation, end = _relation(b, _choose(b.rng, list(REFERENCE_RELATIONS)))
        ref.relation = relation
        ref.said = join_words(b.ws[start:end])  # "the cube next to the bowl"
        b.last_object, b.last_start = ref, start
    return ref, start, end


def _relation(b: _Builder, kind: str) -> tuple[Relation, int]:
    lex = lexicon()
    b.tagged(f"REL.{kind}", words(_choose(b.rng, lex.relations[kind])))
    anchor, _, end = _object_span(b, "ANCHOR", "anchor", "the")
    second = None
    if kind == "between":
        b.plain("and")
        second, _, end = _object_span(b, "ANCHOR2", "anchor", "the")
    return Relation(kind=kind, anchor=anchor, second=second), end  # type: ignore[arg-type]


def _slot(b: _Builder, slot: str) -> None:
    body = slot[1:-1]
    name, has_words, own_words = body.partition("=")
    role, _, kind = name.partition(":")
    kind, _, det = kind.partition("/")
    lex = lexicon()
    rng = b.rng
    if role.startswith("V."):
        verb = role[2:]
        if has_words:
            phrase = words(_choose(rng, own_words.split("|")))
        else:
            base, gerund = verb_forms(_choose(rng, lex.verbs[verb]))
            phrase = words(gerund if b.gerund_next_verb else base)
        b.gerund_next_verb = False
        start, end = b.tagged(role, phrase)
        b.actions.append(_ActionGold(verb=verb, start=start, end=end))
    elif role == "FRONT":
        b.fronted, _, _ = _object_span(b, "SUBJ", kind or "thing", det or "the")
    elif role in ("SUBJ", "DEST", "QOBJ"):
        ref, start, end = _object_span(b, role, kind or "thing", det or "the")
        if role == "SUBJ" and b.fronted is not None:
            ref, b.fronted = b.fronted, None  # "the cube by the bowl, stick it on the tray"
        if role == "QOBJ":
            b.question_object, b.question_span = ref, (start, end)
        elif role == "DEST":
            b.attach_target(Target(object=ref), start, end)
        else:
            action = b.current(start, new=bool(b.actions) and b.actions[-1].subject is not None)
            action.subject = ref
            action.end = max(action.end, end)
    elif role == "REGION":
        region, word = _pick_value(rng, lex.regions)
        if own_words:
            word = _choose(rng, own_words.split("|"))
        phrase = (
            [*_article(rng, det or "the", word), *words(word)] if kind != "bare" else words(word)
        )
        start, end = b.tagged("REGION", b.typoed_span("REGION", phrase))
        b.attach_target(Target(region=region), start, end)
    elif role == "DEG":
        phrase = words(_choose(rng, own_words.split("|") if has_words else lex.degrees))
        start, end = b.tagged("DEG", phrase)
        action = b.current(start)
        action.a_little = True
        action.end = max(action.end, end)
    elif role == "PERSON":
        phrase = words(_choose(rng, own_words.split("|") if has_words else lex.person))
        start, end = b.tagged("PERSON", phrase)
        b.attach_target(Target(person=True), start, end)
    elif role == "TREL":
        start = len(b.ws)
        relation, end = _relation(b, kind or _choose(rng, list(TARGET_RELATIONS)))
        b.attach_target(Target(relation=relation), start, end)
    elif role == "REF":
        described = b.last_object
        if described is None:
            raise ValueError(f"family {b.family.id!r}: {{REF}} with no object before it")
        start = b.last_start
        relation, end = _relation(b, kind or _choose(rng, list(REFERENCE_RELATIONS)))
        described.relation = relation
        described.said = join_words(b.ws[start:end])
        if b.actions and b.actions[-1].subject is described:
            b.actions[-1].end = end
        b.last_object, b.last_start = described, start
    elif role == "CLAUSE":
        clause_kind = kind or _choose(rng, sorted(lex.clauses))
        phrase = _choose(rng, own_words.split("|") if has_words else lex.clauses[clause_kind])
        start, end = b.tagged(f"CL.{clause_kind}", words(phrase))
        obj = None
        if clause_kind == "no_touch":
            obj, _, end = _object_span(b, "AVOID", "thing", "the")
        b.clauses.append(Clause(kind=clause_kind, object=obj, said=join_words(b.ws[start:end])))  # type: ignore[arg-type]
    elif role in _NOISE:
        b.plain(_choose(rng, own_words.split("|") if has_words else _NOISE[role]()))
    else:
        raise ValueError(f"unknown slot {slot!r} in family {b.family.id!r}")


_NOISE: dict[str, Callable[[], list[str]]] = {
    "THEN": lambda: lexicon().then,
    "POLITE": lambda: lexicon().politeness.prefix,
    "HEDGE": lambda: lexicon().hedges,
    "GREET": lambda: lexicon().greetings,
    "FILLER": lambda: lexicon().fillers,
}


def _fill(b: _Builder, template: str) -> None:
    rng = b.rng
    lex = lexicon()
    tokens = _parsed(template)
    fam = b.family
    if fam.intent != "greeting" and rng.random() < P_GREETING:
        b.plain(_choose(rng, lex.greetings), typos=False)  # a question's said starts after it
        if rng.random() < 0.6:
            b.plain(",")
    if fam.intent == "question" and rng.random() < P_QUESTION_OPENER:
        b.plain(_choose(rng, lex.question_openers), typos=False)
    if fam.intent in ("preference", "correction") and rng.random() < P_HEDGE:
        b.plain(_choose(rng, lex.hedges), typos=False)
    starts_with_verb = tokens[0].startswith("{V.") and not _ASKS_ITSELF.search(tokens[0])
    if fam.intent == "instruction" and starts_with_verb and rng.random() < P_POLITE_PREFIX:
        if "=" not in tokens[0] and rng.random() < 0.2:  # a lexicon verb has its gerund
            b.plain(_choose(rng, lex.politeness.gerund_prefix))
            b.gerund_next_verb = True
        else:
            b.plain(_choose(rng, lex.politeness.prefix))
    b.template_start = len(b.ws)
    for i, token in enumerate(tokens):
        if i and token.startswith("{") and rng.random() < P_FILLER:
            b.plain(_choose(rng, lex.fillers))
        if token.startswith("{"):
            _slot(b, token)
        elif token.startswith("("):
            b.plain(_choose(rng, token[1:-1].split("|")))
        else:
            b.plain(token)
    if fam.intent == "instruction" and rng.random() < P_POLITE_SUFFIX:
        b.plain(_choose(rng, lex.politeness.suffix))
    if rng.random() < P_END_PUNCT and not (b.ws and b.tags[-1] == "O" and b.ws[-1] in "?.!"):
        b.plain("?" if fam.intent == "question" else _choose(rng, [".", "!", "."]))


def _render(rng: random.Random, ws: list[str]) -> str:
    """The message as typed: punctuation against its word, some casing."""
    out: list[str] = []
    shout = rng.random() < P_SHOUT
    for i, w in enumerate(ws):
        shown = w.upper() if shout else w
        if i == 0 and rng.random() < P_CAPITALISE:
            shown = shown[:1].upper() + shown[1:]
        if shown == "i" or shown.startswith("i'"):
            shown = "I" + shown[1:]
        decimal = i >= 2 and ws[i - 1] == "." and ws[i - 2].isdigit() and w.isdigit()  # 0.1
        if out and (w in NO_SPACE_BEFORE or out[-1][-1:] in NO_SPACE_AFTER or decimal):
            out[-1] += shown
        else:
            out.append(shown)
    return " ".join(out)


def _action(b: _Builder, gold: _ActionGold) -> Action:
    target = gold.target
    if gold.verb == "give" and target is None:
        target = Target(person=True)  # "can I have the apple": to the person
    end = gold.end
    while end < len(b.ws) and b.ws[end] in PARTICLES:  # "pick the cube up"
        end += 1
    said = join_words(b.ws[gold.start : end])
    return Action(
        verb=gold.verb,  # type: ignore[arg-type]
        subject=gold.subject,
        target=target,
        said=said,
        a_little=partway(gold.verb, target, gold.a_little),
    )


def _question(b: _Builder) -> Question:
    """The question as asked: after any greeting, up to its first question mark."""
    asked = b.ws[b.template_start :]
    if "?" in asked:
        asked = asked[: asked.index("?")]
    kind = b.family.question or "other"
    farthest = asks_farthest(b.ws, kind, set(range(*b.question_span)))
    return Question(kind=kind, object=b.question_object, said=join_words(asked), farthest=farthest)  # type: ignore[arg-type]


def _example(rng: random.Random, fam: Family, index: int) -> Example:
    b = _Builder(rng=rng, family=fam)
    _fill(b, fam.templates[index])
    text = _render(rng, b.ws)
    acts = fam.intent in ACTION_INTENTS
    request = Request(
        text=text,
        intent=fam.intent,  # type: ignore[arg-type]
        actions=[_action(b, a) for a in b.actions] if acts else [],
        clauses=b.clauses if acts else [],
        question=_question(b) if fam.intent == "question" else None,
    )
    return Example(
        text=text,
        words=b.ws,
        tags=b.tags,
        intent=fam.intent,
        question_kind=fam.question if fam.intent == "question" else None,
        request=request,
        template=f"{fam.id}/{index}",
        family=fam.id,
    )


def generate(n: int, seed: int = 0, split: Split | None = None) -> list[Example]:
    """``n`` distinct generated utterances (distinct word sequences), seeded and deterministic;
    ``split`` keeps to the families of one split. The train split draws a group and then one
    of its families, so writing more families for a group adds ways of saying it without
    shifting the mix of intents; dev and test, about one family per group, draw a family
    (which keeps their messages those every checkpoint was measured on)."""
    rng = random.Random(seed)
    pool = [f for f in families() if split is None or family_splits()[f.id] == split]
    if not pool:
        raise ValueError(f"no template family in split {split!r}")
    groups: dict[str, list[Family]] = {}
    for fam in pool:
        groups.setdefault(fam.group, []).append(fam)
    by_group = list(groups.values())
    seen: set[str] = set()
    out: list[Example] = []
    attempts = 0
    while len(out) < n:
        attempts += 1
        if attempts > n * MAX_ATTEMPTS_PER_EXAMPLE:
            raise ValueError(f"generate: only {len(out)} distinct utterances of {n} asked")
        if split == "train":  # a group, then one of its families (see the docstring)
            group = by_group[rng.randrange(len(by_group))]
            fam = group[rng.randrange(len(group))]
        else:
            fam = pool[rng.randrange(len(pool))]
        example = _example(rng, fam, rng.randrange(len(fam.templates)))
        key = " ".join(example.words)
        if key not in seen:
            seen.add(key)
            out.append(example)
    return out
