"""Generated preference statements: the learned extraction's training data (issue 16).

A statement is a message with its label: one class (what the message does to the profile:
``add:placement``, ``remove:confirmation``, ``none`` …) and one BIO tag per word marking the
spans the value is read from (``SUBJ`` and ``TGT`` of a placement, ``OBJ`` of a constraint,
``REG`` a region kept clear, ``NUM`` a height, ``VAL`` a favourite, ``NAME`` a name). Only the
value that stands is tagged: in "I used to like blue but now it's green" green is a ``VAL``
and blue is nothing. The gold operations are never written by hand: ``extraction_model``'s
decoder reads them off the gold class and spans, the same decoder the model's output goes
through, so data and model cannot disagree about what a span means.

The habits people write with are drawn independently of what they say: long preambles and
afterthoughts that name other objects, hedges, politeness, texting and typos, terse
fragments, a one-off instruction beside the lasting wish, English as a second language.
None of the held-out writers' messages (profiles/data/extraction_heldout.jsonl) were used to
write these templates.
"""

from __future__ import annotations

import random
import re
from dataclasses import dataclass

from bus import vocab
from profiles.spelling import spelled

ROLES = ("SUBJ", "TGT", "OBJ", "REG", "NUM", "VAL", "NAME")
OUTSIDE = "O"
TAGS: tuple[str, ...] = (OUTSIDE, *(f"{p}-{role}" for role in ROLES for p in ("B", "I")))
SLOTS_WITH_VALUE = ("placement", "max_height", "no_touch", "careful", "no_stack_on",
                    "keep_clear", "favourite", "name")  # fmt: skip
FIXED_VALUES = ("hand_left", "hand_right", "confirm_always", "confirm_never", "brief",
                "detailed", "formal", "casual")  # fmt: skip
REMOVABLE = ("placement", "max_height", "no_touch", "careful", "no_stack_on", "keep_clear",
             "favourite", "name", "handedness", "confirmation", "verbosity", "tone")  # fmt: skip
CLASSES: tuple[str, ...] = (
    "none",
    "add:free_text",
    *(f"{op}:{slot}" for op in ("add", "supersede") for slot in SLOTS_WITH_VALUE + FIXED_VALUES),
    *(f"remove:{slot}" for slot in REMOVABLE),
)
CLASS_INDEX = {name: i for i, name in enumerate(CLASSES)}
TAG_INDEX = {tag: i for i, tag in enumerate(TAGS)}

P_PREAMBLE = 0.35
P_AFTERTHOUGHT = 0.3
P_HEDGE = 0.25
P_TEXTING = 0.15
P_TYPO_WORD = 0.06  # per word, in a message drawn as typed in a hurry
P_HURRY = 0.2
P_LOWER = 0.3

_WORD_RE = re.compile(r"[A-Za-z0-9]+(?:'[A-Za-z]+)*|[^\sA-Za-z0-9]")


def words(text: str) -> list[str]:
    """The one tokeniser of the extraction: words keep their case (a name is read from its
    span), punctuation is a word of its own, an apostrophe stays inside ("don't")."""
    return _WORD_RE.findall(text.replace("\u2019", "'"))


@dataclass(frozen=True)
class Statement:
    text: str
    words: list[str]
    tags: list[str]
    label: str


# --- what is talked about -----------------------------------------------------------------

_COLOR_GROUPS = ("{c} things", "{c} stuff", "{c} ones", "the {c} ones", "anything {c}",
                 "everything {c}", "{c}s", "the {c}s", "all the {c} things", "{c} items",
                 "{c} objects", "{c} blocks", "the {c} blocks", "my {c} things",
                 "all {c} stuff", "{c} pieces")  # fmt: skip
_SHAPES = {"cube": ("cubes", "the cubes", "all the cubes"),
           "cylinder": ("cylinders", "the cylinders", "any cylinders"),
           "triangle": ("triangles", "the triangles", "triangle blocks"),
           "bar": ("bars", "the bars", "long bars")}  # fmt: skip
_CATEGORY_WORDS = {"fruit": ("fruit", "the fruit", "fruits", "all the fruit", "any fruit"),
                   "toy": ("toys", "the toys", "the kids' toys", "playthings"),
                   "dishes": ("dishes", "the dishes", "crockery", "cutlery", "the crockery"),
                   "stationery": ("stationery", "the stationery", "pens", "office supplies"),
                   "electronics": ("electronics", "gadgets", "the electronics", "devices"),
                   "cleaning": ("cleaning supplies", "the cleaning stuff", "cleaning things"),
                   "bathroom": ("toiletries", "bathroom things", "the bathroom stuff")}  # fmt: skip
_PLURAL = {
    "dice": "dice",
    "teddy bear": "teddy bears",
    "glue stick": "glue sticks",
    "toy car": "toy cars",
    "rubber duck": "rubber ducks",
    "toy robot": "toy robots",
}
_WISH_NOUNS = ("peanuts", "loud noises", "cat", "dog", "mess", "clutter", "neatness", "dust",
               "symmetry", "order", "bright colours", "sharp edges", "kids")  # fmt: skip
_LOOKS = ("symmetrical", "neat", "uncluttered", "tidy", "minimal", "organised", "calm",
          "lined up", "spotless", "cosy", "balanced", "ordered", "like {nonce}",
          "a bit more like {nonce}")  # fmt: skip
_RELATIVES = ("brother", "sister", "mum", "dad", "husband", "wife", "partner", "friend",
              "neighbour", "kid", "daughter", "son", "flatmate", "bro")  # fmt: skip
MATERIALS = ("glass", "porcelain", "china", "ceramic", "wooden", "crystal", "clay")
_FRAGILE_NOUNS = ("vase", "cup", "bowl", "plate", "mug", "jar", "glass", "figurine")
_FIRST_NAMES = ("Sam", "Alex", "Jo", "Priya", "Kofi", "Mei", "Lena", "Tom", "Rosa", "Yusuf",
                "Ana", "Ben", "Chidi", "Dana", "Eli", "Farah", "Gus", "Hana", "Ivan", "Jess",
                "Kim", "Luis", "Maya", "Nico", "Omar", "Pia", "Raj", "Sofia", "Theo", "Uma",
                "Vik", "Wren", "Zoe", "Rob", "Liz", "Max", "Nora", "Ollie", "Bea",
                "Kat")  # fmt: skip
_REGION_WORDS = {"top_left": ("top left", "the top left corner", "upper left", "the back left"),
                 "top_right": ("top right", "the top right corner", "upper right",
                               "the back right corner"),
                 "bottom_left": ("bottom left", "the bottom left corner", "lower left",
                                 "the front left"),
                 "bottom_right": ("bottom right", "the bottom right corner", "lower right",
                                  "the front right corner"),
                 "center": ("the middle", "the centre", "the center", "the middle of the table"),
                 "left": ("the left side", "the left", "the left-hand side", "the left edge"),
                 "right": ("the right side", "the right", "the right-hand side"),
                 "top": ("the top", "the back edge", "the far side", "the top edge"),
                 "bottom": ("the bottom", "the front edge", "the near side",
                            "the bottom edge")}  # fmt: skip
_NUMBERS = {1: ("one", "1"), 2: ("two", "2"), 3: ("three", "3"), 4: ("four", "4"),
            5: ("five", "5")}  # fmt: skip


def _one_of(rng: random.Random, options) -> str:
    return options[rng.randrange(len(options))]


def _subject(rng: random.Random) -> str:
    """A placement's subject as people say it: a colour group, a shape, a category, an
    object (often plural), or a colour and a shape together."""
    pick = rng.random()
    if pick < 0.3:
        return _one_of(rng, _COLOR_GROUPS).format(c=_one_of(rng, vocab.COLORS))
    if pick < 0.42:
        return _one_of(rng, _SHAPES[_one_of(rng, tuple(_SHAPES))])
    if pick < 0.65:
        return _one_of(rng, _CATEGORY_WORDS[_one_of(rng, tuple(_CATEGORY_WORDS))])
    if pick < 0.9:
        name = _one_of(rng, vocab.OBJECTS)
        plural = _PLURAL.get(name, name + ("es" if name.endswith("sh") else "s"))
        return _one_of(rng, (f"the {name}", plural, f"the {plural}", f"my {name}"))
    shape = _one_of(rng, tuple(_SHAPES))
    return f"{_one_of(rng, ('the ', '', 'all the '))}{_one_of(rng, vocab.COLORS)} {shape}s"


def _target(rng: random.Random) -> tuple[str, str]:
    """(the words before the target, the target): a receptacle or a region."""
    if rng.random() < 0.55:
        name = _one_of(rng, vocab.RECEPTACLES)
        if rng.random() < 0.15:
            name = f"{_one_of(rng, vocab.COLORS)} {name}"
        prep = _one_of(rng, ("in", "into", "in", "inside", "on") if name.split()[-1] in
                       ("tray", "shelf") else ("in", "into", "in", "inside"))  # fmt: skip
        return prep, _one_of(rng, ("the ", "the ", "my ", "")) + name
    region = _one_of(rng, tuple(_REGION_WORDS))
    return _one_of(rng, ("in", "at", "on", "over in", "to")), _one_of(rng, _REGION_WORDS[region])


def _other_target(rng: random.Random, target: str) -> str:
    """An older target, not the one that stands."""
    while True:
        other = _target(rng)[1]
        if other != target:
            return other


def _thing(rng: random.Random) -> str:
    """One object a constraint is about, said without its article (the article is outside
    the span): a known object, a colour and a shape, a colour and an object, or a material
    and a noun ("glass vase")."""
    pick = rng.random()
    if pick < 0.4:
        return _one_of(rng, vocab.OBJECTS)
    if pick < 0.65:
        return f"{_one_of(rng, vocab.COLORS)} {_one_of(rng, vocab.SHAPES)}"
    if pick < 0.8:
        return f"{_one_of(rng, vocab.COLORS)} {_one_of(rng, ('cup', 'bowl', 'plate', 'phone'))}"
    return f"{_one_of(rng, MATERIALS)} {_one_of(rng, _FRAGILE_NOUNS)}"


def _nonce(rng: random.Random) -> str:
    """A made-up word (a place, a brand, a style nobody listed): free text is open-ended."""
    syllables = ("za", "qu", "ok", "bri", "lan", "mo", "ter", "vik", "sha", "ul", "pen", "dor")
    word = "".join(rng.choice(syllables) for _ in range(rng.randint(2, 4)))
    return word.capitalize() if rng.random() < 0.5 else word


def _det(rng: random.Random) -> str:
    return _one_of(rng, ("the ", "the ", "my ", "that ", ""))


# --- templates ------------------------------------------------------------------------------
# A template is text with slots: {S} subject, {T} target (its preposition is {p}), {O} an
# object, {R} a region, {N} a number, {V} a favourite, {M} a name. {s2}/{t2}/{v2}/{o2} are
# an older or other value, said but not tagged. {d} is an article for {O}.

PLACEMENT = (
    "{S} go {p} {T}",
    "{S} goes {p} {T}",
    "{S} should go {p} {T}",
    "{S} belong {p} {T}",
    "I like {S} {p} {T}",
    "I'd like {S} {p} {T}",
    "I prefer {S} {p} {T}",
    "please always put {S} {p} {T}",
    "always put {S} {p} {T}",
    "put {S} {p} {T} from now on",
    "I want {S} {p} {T}",
    "I'd rather {S} ended up {p} {T}",
    "keep {S} {p} {T}",
    "{S} live {p} {T}",
    "the place for {S} is {T}",
    "{S} always go {p} {T}",
    "whenever you tidy, {S} go {p} {T}",
    "could {S} always go {p} {T}",
    "I'd really prefer it if {S} were kept {p} {T}",
    "{S} need to go {p} {T}",
    "{S} are to go {p} {T}",
    "my rule is {S} {p} {T}",
    "{S} have their home {p} {T}",
    "it'd be great if {S} always ended up {p} {T}",
    "can you make sure {S} go {p} {T}",
    "I never want {S} lying around, they go {p} {T}",
    "I don't like {S} just sitting on the table, they belong {p} {T}",
    "{S} stay {p} {T}",
    "by default {S} go {p} {T}",
    "every time, {S} {p} {T}",
    "{S}: {T}",
    "{S} -> {T}",
    "{S} {p} {T} always",
    "{S} {p} {T} pls",
    "{S} end up wherever you last used them, fair enough, but I'd much rather they went {p} {T}",
    "I've decided {S} look best {p} {T}, so that's where they go",
    "the thing is I'd really rather {S} ended up {p} {T}",
    "{S} {p} {T}, always, ok",
    "{S} always {p} {T}",
    "{S}. {T}. always.",
)
PLACEMENT_CHANGE = (
    "actually, {S} go {p} {T} now",
    "from now on {S} go {p} {T} instead",
    "I changed my mind, {S} go {p} {T}",
    "{S} used to go {p} {t2} but now they go {p} {T}",
    "I used to want {S} {p} {t2}, but now I'd like them {p} {T}",
    "I know I said {S} go {p} {t2}, but can they go {p} {T} instead",
    "{S} aren't going {p} {t2} any more, put them {p} {T} from now on",
    "not {t2} any more, {S} go {p} {T}",
    "change of plan: {S} {p} {T}",
    "scratch that, {S} belong {p} {T}",
    "{S} should go {p} {T} now, not {t2}",
    "these days I'd rather {S} went {p} {T}",
    "instead of {t2}, {S} go {p} {T} now",
    "correction: {S} {p} {T}, not {t2}",
    "{S} {p} {T} now, not {t2}",
    "I said {t2} before but I'd prefer {S} {p} {T} now",
)
PLACEMENT_REMOVE = (
    "I don't mind where {S} go",
    "I don't mind where {S} go now",
    "forget where {S} go",
    "{S} can go anywhere now",
    "you no longer have to put {S} {p} {t2}",
    "forget the rule about {S}",
    "never mind about {S}",
    "I don't care where {S} end up",
    "there's no need to keep {S} {p} {t2} any more",
    "{S} don't need to go {p} {t2} anymore",
    "drop the rule for {S}",
    "wherever {S} go is fine now",
    "it doesn't matter where {S} go",
    "remember how I said {S} go {p} {t2}? just forget that",
    "nvm where {S} go",
    "you know the rule about {S} going {p} {t2}? drop it",
    "{S} don't have a place any more",
)
MAX_HEIGHT = (
    "never stack more than {N} high",
    "don't stack things more than {N} high",
    "no stacks higher than {N}",
    "I don't like it when you stack stuff more than {N} high",
    "keep towers to {N} blocks at most",
    "at most {N} high please",
    "I can't stand stacks more than {N} high",
    "please never pile things above {N}",
    "no more than {N} blocks in a stack",
    "towers no taller than {N}",
    "stacks of {N} are the limit",
    "I'd rather you didn't stack anything over {N} high",
    "max {N} high",
    "no stacks above {N}",
    "{N} high max",
    "only ever stack {N} high",
)
MAX_HEIGHT_CHANGE = (
    "actually, make it {N} high at most",
    "from now on the limit is {N} high, not {n2}",
    "I used to say {n2} high, but now keep it to {N}",
    "stacks can go up to {N} high now",
)
MAX_HEIGHT_REMOVE = (
    "stack as high as you like",
    "forget the height limit",
    "no height limit any more",
    "you can stack things as high as you want now",
    "I don't mind how high you stack",
)
NO_TOUCH = (
    "never touch {d}{O}",
    "don't touch {d}{O}",
    "please leave {d}{O} alone",
    "keep your hands off {d}{O}",
    "don't move {d}{O}, ever",
    "{d}{O} is off limits",
    "I don't want you touching {d}{O}",
    "stay away from {d}{O}",
    "never move {d}{O}",
    "please don't ever pick up {d}{O}",
    "{d}{O} stays where it is, don't touch it",
    "hands off {d}{O}",
    "do not handle {d}{O}",
    "{d}{O}: don't touch",
    "whatever you do, leave {d}{O} where it is",
)
CAREFUL = (
    "be careful with {d}{O}",
    "please be gentle with {d}{O}",
    "{d}{O} is fragile",
    "handle {d}{O} carefully",
    "go easy with {d}{O}, it breaks easily",
    "don't be rough with {d}{O}",
    "take care with {d}{O}",
    "{d}{O} needs careful handling",
    "be extra careful when you move {d}{O}",
    "gently with {d}{O} please",
    "with anything heavy like {d}{O}, please be careful",
    "{d}{O} breaks if you look at it",
)
NO_STACK_ON = (
    "don't put anything on {d}{O}",
    "never stack anything on {d}{O}",
    "nothing goes on top of {d}{O}",
    "I'd rather you didn't put anything on {d}{O}",
    "don't pile things on {d}{O}",
    "keep {d}{O} clear of stuff on top",
    "nothing on {d}{O}, ever",
    "never put things on top of {d}{O}",
    "{d}{O} isn't for stacking on",
    "please don't stack on {d}{O}",
)
KEEP_CLEAR = (
    "keep {R} clear",
    "leave {R} empty",
    "nothing goes in {R}",
    "don't put anything in {R}",
    "I like {R} kept clear",
    "please keep {R} free",
    "{R} should stay empty",
    "never leave anything in {R}",
    "I want {R} clear at all times",
    "{R}: keep it clear",
)
CONSTRAINT_REMOVE = {
    "no_touch": ("you can touch {d}{O} now", "it's fine to move {d}{O} now",
                 "forget what I said about not touching {d}{O}",
                 "{d}{O} isn't off limits any more"),
    "careful": ("you don't need to be careful with {d}{O} any more",
                "{d}{O} isn't fragile after all, no need to be gentle"),
    "no_stack_on": ("you can put things on {d}{O} now", "stacking on {d}{O} is fine now"),
    "keep_clear": ("you can use {R} now", "{R} doesn't need to be clear any more",
                   "I no longer care about {R} being clear"),
}  # fmt: skip
FAVOURITE = (
    "my favourite colour is {V}",
    "{V} is my favourite",
    "I love {V}",
    "I really like {V}",
    "my favourite shape is {V}",
    "fave shape: {V}",
    "{V} r my fav",
    "fav colour {V}",
    "{V} are my favourite shape",
    "I've always loved {V} best",
    "if I had to pick, {V}",
    "{V} has always been my favourite colour",
    "my favourite is {V}",
    "I'm a big fan of {V}",
    "nothing beats {V}",
    "my fave is {V}",
    "favourite colour: {V}",
    "I adore {V}",
)
FAVOURITE_OBJECT = (
    "my favourite thing is {d}{V}",
    "I love {d}{V}",
    "{d}{V} is my favourite",
    "I'm really fond of {d}{V}",
    "my favourite toy is {d}{V}",
)
FAVOURITE_CHANGE = (
    "I used to like {v2} but now it's {V}",
    "{v2} isn't my favourite any more, it's {V} now",
    "I've gone off {v2}, I prefer {V} now",
    "my favourite used to be {v2}, now it's {V}",
    "actually my favourite is {V}, not {v2}",
    "I don't love {v2} any more; it's {V} I love now",
    "these days my favourite colour is {V}",
)
FAVOURITE_REMOVE = (
    "forget my favourite colour",
    "I don't have a favourite colour any more",
    "{v2} isn't my favourite any more",
    "never mind my favourite",
)
NAME = (
    "call me {M}",
    "my name is {M}",
    "I'm {M}",
    "you can call me {M}",
    "just call me {M}",
    "I go by {M}",
    "name's {M}",
    "please call me {M}",
    "people call me {M}",
    "don't call me {m2}, it's {M}",
    "I'd rather you didn't call me {m2}, call me {M}",
    "I don't go by {m2}, call me {M}",
    "nobody calls me {m2}, it's {M}",
)
NAME_CHANGE = (
    "actually, call me {M} instead",
    "I changed my mind, call me {M} from now on",
    "I used to say {m2}, but call me {M} now",
    "not {m2} any more, {M}",
)
NAME_REMOVE = ("forget my name", "stop calling me by my name", "don't use my name any more")
FIXED = {
    "hand_left": ("I'm left-handed", "I'm a lefty", "I write with my left hand",
                  "I use my left hand", "left-handed here", "I'm not right-handed, I'm a lefty",
                  "hand things to my left, I'm left-handed"),
    "hand_right": ("I'm right-handed", "I'm a righty", "I use my right hand",
                   "right-handed", "I'm not a lefty, I'm right-handed"),
    "confirm_always": ("ask first. always", "always ask", "ask me first pls", "permission first",
                       "always ask before you move anything", "check with me first before "
                       "moving stuff", "please ask me before you do anything",
                       "get my permission first", "ask before moving things",
                       "I'd like you to confirm with me before you act"),
    "confirm_never": ("no asking, just do it", "don't ask first", "never ask, just go",
                      "you don't need to ask me first", "just go ahead, no need to ask",
                      "stop asking for permission", "don't ask, just do it",
                      "no need to check with me before moving things"),
    "brief": ("keep your answers short", "be brief", "I'd rather you kept it short",
              "I'd much rather you kept your answers short", "short answers. always",
              "shorter answers please", "I don't want long explanations",
              "just the short version please", "less talking", "skip the details"),
    "detailed": ("explain things in detail", "tell me everything you're doing",
                 "I like detailed explanations", "walk me through each step",
                 "give me more detail please", "explain your reasoning properly"),
    "formal": ("please be more formal", "speak formally to me", "keep it professional",
               "I'd prefer a formal tone"),
    "casual": ("be more casual", "no need to be so formal", "talk to me casually",
               "casual is fine", "relax, be informal with me"),
}  # fmt: skip
FIXED_CHANGE = {
    "brief": ("I used to like detail but now I want short answers",),
    "detailed": ("I used to want short answers but now explain things properly",),
    "confirm_always": ("actually, do ask me before you move things",),
    "confirm_never": ("actually you don't have to ask any more",),
}
FIXED_REMOVE = {
    "confirmation": (
        "I no longer need you to ask before moving things",
        "I said you should always ask first, but you don't need to any more",
        "you don't have to ask first any more",
        "no more asking first, it's fine",
        "forget the asking rule",
        "you don't have to check with me any more",
    ),
    "verbosity": ("forget what I said about short answers",),
    "tone": ("forget about the formal thing",),
    "handedness": ("forget which hand I use",),
}
FREE_TEXT = (
    "I'm allergic to {w}",
    "please work {how}",
    "I like the table {look}",
    "I hate {w}",
    "I prefer things {look}",
    "I like it {look} by the evening",
    "I care a lot about {w}",
    "I like my desk to look {look}",
    "I'd rather you moved {how} around the {w}",
    "it matters to me that the table is {look}",
    "I want similar things grouped together",
    "I like my {place} to be {look}",
    "I prefer my {place} {look}",
    "please always move {how}",
    "it bothers me when the {place} isn't {look}",
    "I'd love the {place} to feel {look}",
    "I like to keep my {place} {look}",
    "I can't stand a {place} that isn't {look}",
)
NONE = (
    "put {d}{O} {p} {T}",
    "can you put {S} {p} {T} for me",
    "move {d}{O} to {R}",
    "pick up {d}{O}",
    "stack {d}{O} on {d}{o2}",
    "where is {d}{O}?",
    "what colour is {d}{O}?",
    "how many things are on the table?",
    "is there a {V} block?",
    "thanks, that was great",
    "hello there",
    "I'm tired today",
    "it's raining",
    "what did you just do?",
    "undo that",
    "stop",
    "I like that you did that so fast",
    "that looks good",
    "I never said {S} go {p} {T}, did I?",
    "did I tell you where {S} go?",
    "the {V} one is nice",
    "I bought {d}{O} yesterday",
    "is {d}{O} fragile?",
    "I think {d}{O} is on the table",
    "where do {S} go?",
    "what's my favourite colour?",
    "what do you know about me?",
    "push {d}{O} a bit",
    "give me {d}{O}",
    "wow, {S} look nice {p} {T}",
    "my sister loves {V}",
    "my friend is left-handed",
    "{d}{O}? I don't know",
    "could you tidy up?",
    "brb",
    "ok",
    "lol",
    "hmm",
    "k",
    "sure thing",
    "my {rel} loves {V}",
    "lol my {rel} loves {V}",
    "my {rel} prefers {S} {p} {T}",
    "my {rel} is a lefty",
    "my {rel}'s robot always asks before moving things",
    "I like that {V} one you just put down",
    "I like how you did that",
    "nice, I like it",
    "I didn't like how long that took",
    "that took ages",
    "you were slow today",
    "I don't think I've ever had a favourite colour",
    "I never had a favourite shape",
    "{d}{O} in {T}, please",
    "{O}. {T}. now.",
    "{O} in {T} pls",
    "{O} to {T} now",
    "put {S} {p} {T} just this once",
    "for now, put {d}{O} {p} {T}",
    "my {rel} calls me {M} sometimes",
    "did I ever tell you my name?",
)

PREAMBLES = (
    "my {rel} used to have one of these robots and",
    "before I forget,",
    "I forgot to mention,",
    "I keep forgetting to say this, but",
    "my {rel} loves it when things are messy, but me,",
    "the {v2} ones used to be everywhere, anyway,",
    "so my {rel} was here earlier and",
    "I was reading about robots the other day, and some can cook now, which is wild, anyway,",
    "it's been a long week, work has been crazy, so",
    "sorry if I'm rambling, but",
    "so",
    "ok so",
    "anyway",
    "right, so",
    "you know what",
    "oh, by the way",
    "one more thing",
    "I've been meaning to say",
    "just so you know",
    "sorry, this is random, but",
    "so yesterday my kid had {d}{o2} out and, anyway,",
    "my partner thinks I'm fussy, but",
    "I was talking to my neighbour about robots and",
    "after what happened with {d}{o2},",
    "I keep forgetting to tell you, and it matters,",
    "hmm, let me think,",
    "listen,",
    "I know this sounds silly, but",
    "okay, here's the thing:",
)
AFTERTHOUGHTS = (
    "because otherwise it rolls around and I end up chasing {o2}s under the couch",
    "the {o2} can stay where it is though",
    "my {rel} would agree with me",
    "I've told my {rel} the same thing",
    "if you could remember that for next time",
    "it's been driving me a bit mad, to be honest",
    "anyway, thanks, you're doing great",
    "if that makes sense",
    "thanks",
    "it just looks nicer",
    "otherwise it drives me mad",
    "because {d}{o2} keeps getting in the way",
    "just so you know for the future",
    "I'd feel a lot better",
    "my mum always did it that way",
    "ok?",
    "cheers",
    "lol",
    "if that's alright",
    "it's a long story",
    "the {v2} one too maybe, never mind",
)
HEDGES = ("I think", "honestly", "I guess", "to be honest", "if you don't mind",
          "if it's not too much trouble", "would you mind if", "kindly", "maybe",
          "basically")  # fmt: skip
TEXTING = {"you": "u", "please": "pls", "the": "teh", "are": "r", "okay": "k",
           "because": "cuz", "really": "rly", "thanks": "thx", "to": "2"}  # fmt: skip

GROUPS: dict[str, tuple[tuple[str, ...], str]] = {
    "placement": (PLACEMENT, "add:placement"),
    "placement_change": (PLACEMENT_CHANGE, "supersede:placement"),
    "placement_remove": (PLACEMENT_REMOVE, "remove:placement"),
    "max_height": (MAX_HEIGHT, "add:max_height"),
    "max_height_change": (MAX_HEIGHT_CHANGE, "supersede:max_height"),
    "max_height_remove": (MAX_HEIGHT_REMOVE, "remove:max_height"),
    "no_touch": (NO_TOUCH, "add:no_touch"),
    "careful": (CAREFUL, "add:careful"),
    "no_stack_on": (NO_STACK_ON, "add:no_stack_on"),
    "keep_clear": (KEEP_CLEAR, "add:keep_clear"),
    **{f"{k}_remove": (v, f"remove:{k}") for k, v in CONSTRAINT_REMOVE.items()},
    "favourite": (FAVOURITE, "add:favourite"),
    "favourite_object": (FAVOURITE_OBJECT, "add:favourite"),
    "favourite_change": (FAVOURITE_CHANGE, "supersede:favourite"),
    "favourite_remove": (FAVOURITE_REMOVE, "remove:favourite"),
    "name": (NAME, "add:name"),
    "name_change": (NAME_CHANGE, "supersede:name"),
    "name_remove": (NAME_REMOVE, "remove:name"),
    **{k: (v, f"add:{k}") for k, v in FIXED.items()},
    **{f"{k}_change": (v, f"supersede:{k}") for k, v in FIXED_CHANGE.items()},
    **{f"{k}_remove": (v, f"remove:{k}") for k, v in FIXED_REMOVE.items()},
    "free_text": (FREE_TEXT, "add:free_text"),
    "none": (NONE, "none"),
}
GROUP_WEIGHT = {"none": 4.0, "placement": 3.0, "placement_change": 1.5, "free_text": 1.5}


def _favourite_value(rng: random.Random, by_object: bool) -> str:
    if by_object:
        return _one_of(rng, vocab.OBJECTS)
    if rng.random() < 0.75:
        return _one_of(rng, vocab.COLORS)
    return _one_of(rng, ("cubes", "cylinders", "triangles", "bars"))


def _fill(template: str, rng: random.Random, group: str, label: str) -> list[tuple[str, str]]:
    """The template's pieces, each (text, role or "" for untagged words)."""
    value_tagged = label != "none"
    p, t_words = _target(rng)
    fills: dict[str, tuple[str, str]] = {
        "S": (_subject(rng), "SUBJ"),
        "T": (t_words, "TGT"),
        "p": (p, ""),
        "O": (_thing(rng), "OBJ"),
        "d": (_det(rng), ""),
        "R": (_one_of(rng, _REGION_WORDS[_one_of(rng, tuple(_REGION_WORDS))]), "REG"),
        "V": (_favourite_value(rng, group == "favourite_object"), "VAL"),
        "M": (_one_of(rng, _FIRST_NAMES), "NAME"),
        "t2": (_other_target(rng, t_words), ""),
        "o2": (_thing(rng), ""),
        "v2": (_favourite_value(rng, False), ""),
        "m2": (_one_of(rng, _FIRST_NAMES), ""),
        "rel": (_one_of(rng, _RELATIVES), ""),
        "w": (_one_of(rng, _WISH_NOUNS), ""),
        "how": (_one_of(rng, ("slowly", "quietly", "carefully", "gently", "calmly")), ""),
        "look": (_one_of(rng, _LOOKS).format(nonce=_nonce(rng)), ""),
        "place": (_one_of(rng, ("desk", "table", "workspace", "kitchen", "shelf area")), ""),
    }
    levels = rng.randint(1, 5)
    if group == "favourite" and "colour" in template:
        fills["V"] = (_one_of(rng, vocab.COLORS), "VAL")
    fills["N"] = (_one_of(rng, _NUMBERS[levels]), "NUM")
    fills["n2"] = (_one_of(rng, _NUMBERS[max(1, (levels % 5) + 1)]), "")
    pieces: list[tuple[str, str]] = []
    for i, part in enumerate(re.split(r"\{(\w+)\}", template)):
        if i % 2 == 0:
            if part:
                pieces.append((part, ""))
            continue
        text, role = fills[part]
        pieces.append((text, role if value_tagged else ""))
    return pieces


def _wrap(pieces: list[tuple[str, str]], rng: random.Random) -> list[tuple[str, str]]:
    """The habits: a preamble, a hedge, an afterthought, each drawn on its own."""
    out = list(pieces)
    if rng.random() < P_HEDGE:
        out.insert(0, (_one_of(rng, HEDGES) + " ", ""))
    if rng.random() < P_PREAMBLE:
        pre = _fill(_one_of(rng, PREAMBLES), rng, "none", "none")
        out = [*pre, (" ", ""), *out]
    if rng.random() < P_AFTERTHOUGHT:
        after = _fill(_one_of(rng, AFTERTHOUGHTS), rng, "none", "none")
        out = [*out, (_one_of(rng, (", ", " - ", ". ", ", ")), ""), *after]
    end = _one_of(rng, (".", "", "!", ".", " please.", ""))
    return [*out, (end, "")]


def _typo(word: str, rng: random.Random) -> str:
    if len(word) < 4 or not word.isalpha():
        return word
    i = rng.randrange(1, len(word) - 1)
    kind = rng.random()
    if kind < 0.4:
        return word[:i] + word[i + 1 :]  # a letter dropped
    if kind < 0.8:
        return word[:i] + word[i + 1] + word[i] + word[i + 2 :]  # two swapped
    return word[:i] + word[i] + word[i:]  # one doubled


def generate(n: int, seed: int) -> list[Statement]:
    """``n`` statements drawn by ``seed``: a group (by weight), one of its templates, fills,
    habits. The same (n, seed) gives the same statements."""
    rng = random.Random(seed)
    names = list(GROUPS)
    weights = [GROUP_WEIGHT.get(name, 1.0) for name in names]
    out: list[Statement] = []
    while len(out) < n:
        group = rng.choices(names, weights)[0]
        templates, label = GROUPS[group]
        pieces = _wrap(_fill(_one_of(rng, templates), rng, group, label), rng)
        hurry = rng.random() < P_HURRY
        texting = rng.random() < P_TEXTING
        lower = hurry or rng.random() < P_LOWER
        ws: list[str] = []
        tags: list[str] = []
        for text, role in pieces:
            for k, word in enumerate(words(text)):
                if role != "NAME":
                    if texting:
                        word = TEXTING.get(word.lower(), word)
                    if hurry and rng.random() < P_TYPO_WORD:
                        typo = _typo(word, rng)
                        # in a value, only a typo the decoder reads back (profiles.spelling)
                        word = typo if role == "" or spelled(typo) == word.lower() else word
                    if lower:
                        word = word.lower()
                ws.append(word)
                tags.append(OUTSIDE if not role else f"{'B' if k == 0 else 'I'}-{role}")
        if hurry:
            keep = [i for i, w in enumerate(ws) if w not in ".!?" or i != len(ws) - 1]
            ws, tags = [ws[i] for i in keep], [tags[i] for i in keep]
        if not ws:
            continue
        out.append(Statement(" ".join(ws), ws, tags, label))
    return out
