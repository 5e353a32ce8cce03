"""The synonym sets the generator says things with and the decoder reads them back by
(issue 13): verbs per Verb, colour, shape, size, name, category and receptacle words,
regions, relations, ordinals, superlatives, pronouns, quantifiers, politeness, fillers,
hedges and constraint clauses. The words are data (data/lexicon.json); this module loads
them, typed, and turns a tagged span's words into a value with :func:`normalise`.
"""

from __future__ import annotations

from functools import cache, lru_cache
from itertools import pairwise
from pathlib import Path

import msgspec

from agents.understanding.tags import OBJECT_ROLES, is_punct, join_words
from bus.request_messages import ObjectRef
from bus.vocab import CATEGORIES, COLORS, OBJECTS, RECEPTACLES, REGIONS, SHAPES
from language.spelling import Speller

LEXICON_PATH = Path(__file__).parent / "data" / "lexicon.json"
MAX_PHRASE_WORDS = 5
SIDE_ADJECTIVES = ("left", "right", "front", "back")  # "the left bar": the leftmost one
MIN_FUZZY_LENGTH = 4  # shorter words are too easily one edit from another word
# texting's short spellings of colours, too short to be corrected as typos ("the blu cube");
# not in lexicon.json's synonym sets, so the generator writes one only as a typo it keeps
# (its typo filter reads spans through canonical)
SHORT_SPELLINGS = {"blu": "blue", "grn": "green", "ylw": "yellow",
                   "wht": "white", "purp": "purple", "prpl": "purple", "pnk": "pink",
                   "brn": "brown", "orng": "orange", "gry": "gray"}  # fmt: skip
AMBIGUOUS_COLOR_NAME = "orange"  # a colour before a noun, the fruit otherwise


class Politeness(msgspec.Struct, forbid_unknown_fields=True):
    prefix: list[str]
    gerund_prefix: list[str]  # "would you mind" + putting
    suffix: list[str]


class Lexicon(msgspec.Struct, forbid_unknown_fields=True):
    """data/lexicon.json as typed data; a verb entry is "base|gerund" ("pick up|picking up")."""

    verbs: dict[str, list[str]]
    colors: dict[str, list[str]]
    color_plurals: dict[str, list[str]]
    shapes: dict[str, list[str]]
    shape_plurals: dict[str, list[str]]
    sizes: dict[str, list[str]]
    names: dict[str, list[str]]
    name_plurals: dict[str, list[str]]
    categories: dict[str, list[str]]
    category_plurals: dict[str, list[str]]
    receptacles: dict[str, list[str]]
    nouns: list[str]
    noun_plurals: list[str]
    determiners: list[str]
    pronouns: dict[str, list[str]]
    plural_pronouns: list[str]
    quantifiers: list[str]
    everything: list[str]
    ordinals: dict[str, list[str]]
    ordinal_axes: dict[str, list[str]]
    extremes: dict[str, list[str]]
    superlatives: dict[str, list[str]]
    favourite: list[str]  # "my favourite block": the profile fills it in
    entity_words: list[str]  # "object 2", "<obj_2>": named by its id
    regions: dict[str, list[str]]
    region_words: dict[str, list[str]]
    relations: dict[str, list[str]]
    person: list[str]
    degrees: list[str]  # "a bit", "slightly": a push or place only part of the way
    politeness: Politeness
    greetings: list[str]
    question_openers: list[str]  # "quick question," before a question: not part of it
    fillers: list[str]
    hedges: list[str]
    then: list[str]
    clauses: dict[str, list[str]]


def _check(lexicon: Lexicon) -> None:
    """Every normalised value is a word of the world (bus/vocab.py)."""
    checks = (
        ("colors", lexicon.colors, COLORS),
        ("color_plurals", lexicon.color_plurals, COLORS),
        ("shapes", lexicon.shapes, SHAPES),
        ("shape_plurals", lexicon.shape_plurals, SHAPES),
        ("names", lexicon.names, OBJECTS),
        ("name_plurals", lexicon.name_plurals, OBJECTS),
        ("categories", lexicon.categories, CATEGORIES),
        ("category_plurals", lexicon.category_plurals, CATEGORIES),
        ("receptacles", lexicon.receptacles, RECEPTACLES),
        ("regions", lexicon.regions, REGIONS),
    )
    for section, table, allowed in checks:
        for value in table:
            if value not in allowed:
                raise ValueError(f"{LEXICON_PATH}: {section} value {value!r} not in {allowed}")


@cache
def lexicon() -> Lexicon:
    loaded = msgspec.json.decode(LEXICON_PATH.read_bytes(), type=Lexicon)
    _check(loaded)
    return loaded


def verb_forms(entry: str) -> tuple[str, str]:
    """("pick up", "picking up") from a verb entry "pick up|picking up"."""
    base, _, gerund = entry.partition("|")
    return base, gerund or base


# A feature is (kind, value): what one phrase inside an object span says about the object.
Feature = tuple[str, object]


@cache
def _object_phrases() -> dict[tuple[str, ...], tuple[Feature, ...]]:
    lex = lexicon()
    table: dict[tuple[str, ...], list[Feature]] = {}

    def add(phrase: str, feature: Feature) -> None:
        key = tuple(phrase.split())
        if len(key) > MAX_PHRASE_WORDS:
            raise ValueError(f"phrase {phrase!r} is longer than {MAX_PHRASE_WORDS} words")
        if feature not in table.setdefault(key, []):
            table[key].append(feature)

    sections: tuple[tuple[str, dict[str, list[str]]], ...] = (
        ("color", lex.colors),
        ("color_plural", lex.color_plurals),
        ("shape", lex.shapes),
        ("shape_plural", lex.shape_plurals),
        ("size", lex.sizes),
        ("name", lex.names),
        ("name_plural", lex.name_plurals),
        ("category", lex.categories),
        ("category_plural", lex.category_plurals),
        ("receptacle", lex.receptacles),
        ("pronoun", lex.pronouns),
        ("ordinal", lex.ordinals),
        ("axis", lex.ordinal_axes),
        ("extreme", lex.extremes),
        ("superlative", lex.superlatives),
    )
    for kind, section in sections:
        for value, phrases in section.items():
            for phrase in phrases:
                add(phrase, (kind, int(value) if kind == "ordinal" else value))
    for kind, phrases in (
        ("noun", lex.nouns),
        ("noun_plural", lex.noun_plurals),
        ("plural_pronoun", lex.plural_pronouns),
        ("quantifier", lex.quantifiers),
        ("everything", lex.everything),
        ("det", lex.determiners),
        ("favourite", lex.favourite),
    ):
        for phrase in phrases:
            add(phrase, (kind, None))
    return {key: tuple(features) for key, features in table.items()}


@cache
def far_words() -> frozenset[str]:
    """The words that turn a distance question around ("what is furthest from me"): the head
    words of the lexicon's ``farthest_from_me`` phrases."""
    return frozenset(phrase.split()[0] for phrase in lexicon().superlatives["farthest_from_me"])


@cache
def _region_words() -> dict[str, str]:
    return {w: axis for axis, ws in lexicon().region_words.items() for w in ws}


@cache
def _vocabulary() -> frozenset[str]:
    """Every word the decoder reads a value from: what a typo is corrected towards."""
    found = {w for key in _object_phrases() for w in key}
    found |= set(_region_words()) | set(lexicon().entity_words)
    return frozenset(found)


@cache
def _speller() -> Speller:
    """The vocabulary's words long enough to be corrected towards, for their candidates."""
    return Speller({w: 1 for w in _vocabulary() if len(w) >= MIN_FUZZY_LENGTH})


@lru_cache(maxsize=65536)
def canonical(word: str) -> str:
    """``word``, or the one vocabulary word a single typo away from it ("rde" stays, "bleu"
    becomes "blue", and texting's "blu" too); ambiguous corrections are not made."""
    if word in SHORT_SPELLINGS:
        return SHORT_SPELLINGS[word]
    if word in _vocabulary() or len(word) < MIN_FUZZY_LENGTH:
        return word
    matches = _speller().candidates(word)
    return next(iter(matches)) if len(matches) == 1 else word


def _features(ws: list[str]) -> list[Feature]:
    """The features of an object span's words, longest phrase first, left to right. A name
    right before another name modifies it, so the second is the object ("rubber ducky" is
    the duck, "pencil eraser" the eraser): English compounds are head-final."""
    table = _object_phrases()
    found: list[Feature] = []
    i = ended = 0
    while i < len(ws):
        for n in range(min(MAX_PHRASE_WORDS, len(ws) - i), 0, -1):
            features = table.get(tuple(ws[i : i + n]))
            if features is not None:
                feature = features[0] if len(features) == 1 else ("ambiguous", features)
                if feature[0] == "name" and found and found[-1][0] == "name" and ended == i:
                    found.pop()
                found.append(feature)
                i += n
                ended = i
                break
        else:
            if ws[i] in SIDE_ADJECTIVES and _describes(ws[i + 1 :], table):
                found.append(("extreme", ws[i]))
            i += 1
    return found


def _describes(ws: list[str], table: dict[tuple[str, ...], tuple[Feature, ...]]) -> bool:
    """Whether ``ws`` opens with a word that describes an object (a colour, size or head):
    what a side adjective must stand before ("the left red bar", not "left of the cube")."""
    return any(
        kind in DESCRIBING_KINDS
        for n in range(min(MAX_PHRASE_WORDS, len(ws)), 0, -1)
        for kind, _ in table.get(tuple(ws[:n]), ())
    )


HEAD_KINDS = frozenset(
    {"shape", "shape_plural", "name", "name_plural", "category", "category_plural",
     "receptacle", "noun", "noun_plural", "everything"}
)  # fmt: skip
DESCRIBING_KINDS = HEAD_KINDS | {"color", "color_plural", "size"}
PLURAL_KINDS = frozenset(
    {"color_plural", "shape_plural", "name_plural", "category_plural", "noun_plural",
     "plural_pronoun", "quantifier", "everything"}
)  # fmt: skip


def _is_head(feature: Feature) -> bool:
    kind, value = feature
    if kind == "ambiguous":
        return any(k in HEAD_KINDS for k, _ in value)  # type: ignore[attr-defined]
    return kind in HEAD_KINDS


def _resolve(features: list[Feature], role: str) -> list[Feature]:
    """Pick one reading of each ambiguous phrase: "orange" is a colour before a noun and the
    fruit otherwise."""
    resolved: list[Feature] = []
    for i, (kind, value) in enumerate(features):
        if kind != "ambiguous":
            resolved.append((kind, value))
            continue
        options = dict(value)  # type: ignore[arg-type]
        if "color" in options:
            head_after = any(_is_head(f) for f in features[i + 1 :])
            pick = "color" if head_after else "name"
            resolved.append((pick, options[pick]))
        else:
            resolved.append(next(iter(options.items())))
    return resolved


def _entity(ws: list[str]) -> int | None:
    """The id an object is named by ("object 2", "obj 3", "<obj_2>"), or None."""
    said = [w for w in ws if not is_punct(w)]
    for before, word in pairwise(said):
        if word.isdigit() and canonical(before) in lexicon().entity_words:
            return int(word)
    return None


def object_ref(role: str, ws: list[str]) -> ObjectRef:
    """The description an object span gives ("the second big red block from the left").
    An object named by its id is that id and nothing else."""
    entity = _entity(ws)
    if entity is not None:
        return ObjectRef(said=join_words(ws), entity=entity)
    fields: dict[str, object] = {}
    every = headed = False
    for kind, value in _resolve(_features([canonical(w) for w in ws if not is_punct(w)]), role):
        if kind == "pronoun" and headed:
            continue  # "the cube that is by the bowl": a relative pronoun, not a reference
        headed = headed or kind in HEAD_KINDS
        every = every or kind in PLURAL_KINDS
        field = kind.removesuffix("_plural")
        if kind == "plural_pronoun":
            fields.setdefault("pronoun", "it")
        elif kind == "extreme":
            fields.setdefault("ordinal", 1)
            fields.setdefault("ordinal_axis", value)
        elif kind == "favourite":
            fields["favourite"] = True
        elif kind == "axis":
            fields.setdefault("ordinal_axis", value)
        elif field in ("color", "shape", "size", "name", "category", "receptacle", "pronoun",
                       "ordinal", "superlative"):  # fmt: skip
            fields.setdefault(field, value)
    return ObjectRef(said=join_words(ws), every=every, **fields)  # type: ignore[arg-type]


def region(ws: list[str]) -> str | None:
    """The region a span names ("the upper left corner" -> "top_left"), or None."""
    axes = {_region_words().get(canonical(w)) for w in ws} - {None}
    vertical = next((a for a in ("top", "bottom") if a in axes), None)
    horizontal = next((a for a in ("left", "right") if a in axes), None)
    if vertical and horizontal:
        return f"{vertical}_{horizontal}"
    return horizontal or vertical or ("center" if "center" in axes else None)


@cache
def _leading_noise() -> frozenset[tuple[str, ...]]:
    lex = lexicon()
    leading = [*lex.greetings, *lex.question_openers, *lex.fillers, *lex.hedges]
    return frozenset(tuple(w for w in p.split() if not is_punct(w)) for p in leading)


def past_phrases(ws: list[str], start: int, phrases: frozenset[tuple[str, ...]]) -> int:
    """Where ``ws`` from ``start`` stops being punctuation or one of ``phrases`` (word
    tuples without punctuation, the longest matched first)."""
    longest = max(map(len, phrases), default=0)
    i = start
    while i < len(ws):
        if is_punct(ws[i]):
            i += 1
            continue
        n = next((n for n in range(longest, 0, -1) if tuple(ws[i : i + n]) in phrases), 0)
        if not n:
            break
        i += n
    return i


def without_leading_noise(ws: list[str]) -> int:
    """Where a message starts after its greeting, fillers and punctuation ("hey, um what
    ..."): the index of its first word that says something."""
    return past_phrases(ws, 0, _leading_noise())


def normalise(role: str, ws: list[str]) -> ObjectRef | str | None:
    """A tagged span's value: an ObjectRef for an object role, a region name for REGION."""
    if role in OBJECT_ROLES:
        return object_ref(role, ws)
    if role == "REGION":
        return region(ws)
    raise ValueError(f"normalise: role {role!r} has no value; expected REGION or {OBJECT_ROLES}")
