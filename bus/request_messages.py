"""What a person's message asks, as the understanding step writes it (issue 13).

One message becomes one :class:`Request`: its intent, the actions it asks for in order, the
constraint clauses said with them, the question it asks, and whether it states a preference
or corrects one. Objects are *descriptions* (what the person said: colour, shape, size,
name, category, a pronoun, an ordinal, a relation to another object), not ids: grounding
them in the live scene is the next step's job, so the same Request can be read against any
scene, and "I can't see that" stays a grounding answer, not a parsing one.

Words are normalised to the world's vocabulary (bus/vocab.py: colours, shapes, categories,
regions); ``said`` keeps the person's own words of each part.
"""

from __future__ import annotations

from typing import Literal

from bus.schema import Message

REQUEST_VERSION = 2  # 2: Action.a_little
Intent = Literal[
    "instruction",  # do something now
    "preference",  # how things should be from now on ("I like red things top left")
    "correction",  # change a preference after a job ("no, reds go bottom right")
    "question",  # about the scene
    "why",  # explain the last job
    "profile",  # what do you know about me
    "forget",  # erase me
    "export",  # my data
    "cancel",  # stop
    "confirm",  # yes
    "deny",  # no
    "greeting",
    "thanks",
    "help",
    "undo",  # put it back where it was
    "unknown",  # none of these: said back honestly, never guessed
]
INTENTS: tuple[str, ...] = Intent.__args__  # type: ignore[attr-defined]
Verb = Literal[
    "pick",  # pick up and hold
    "place",  # put somewhere: a region, a receptacle, on an object, or relative to one
    "stack",  # put on top of another object
    "push",  # slide along the table
    "sort",  # by colour into corners
    "tidy",  # everything to where it belongs
    "tower",  # stack everything (named) into one tower
    "give",  # hand to the person
]
VERBS: tuple[str, ...] = Verb.__args__  # type: ignore[attr-defined]
RelationKind = Literal[
    "left_of", "right_of", "behind", "in_front_of", "next_to", "between", "on", "under",
]  # fmt: skip
RELATIONS: tuple[str, ...] = RelationKind.__args__  # type: ignore[attr-defined]
OrdinalAxis = Literal["left", "right", "front", "back", "none"]
QuestionKind = Literal[
    "see",  # what is on the table
    "count",  # how many X
    "exists",  # is there an X
    "which",  # which X is ... (a superlative or relation: "which block is closest to me")
    "where",  # where is X
    "color",  # what colour is X (a model family)
    "pickable",  # can you pick X up (a model family)
    "holding",  # what are you holding
    "on",  # what is on X
    "under",  # what is under X
    "nearest",  # what is nearest to me / to X
    "other",  # a question none of these: answered "I can't tell"
]
QUESTION_KINDS: tuple[str, ...] = QuestionKind.__args__  # type: ignore[attr-defined]
ClauseKind = Literal["no_touch", "max_height", "keep_clear"]


class Relation(Message):
    """An object's place relative to others: "left of the cube", "between A and B"."""

    SCHEMA = "tt.Relation"

    kind: RelationKind
    anchor: ObjectRef
    second: ObjectRef | None = None  # "between": the other anchor


class ObjectRef(Message):
    """A description of one object (or, with ``every``, of a group) as the person gave it."""

    SCHEMA = "tt.ObjectRef"

    said: str = ""  # the words, as said ("the big red one")
    color: str | None = None  # bus.vocab.COLORS
    shape: str | None = None  # bus.vocab.SHAPES ("block": any block)
    size: Literal["small", "large"] | None = None
    name: str | None = None  # a household object ("apple"), bus.vocab.OBJECTS
    category: str | None = None  # bus.vocab.CATEGORIES ("fruit")
    receptacle: str | None = None  # bus.vocab.RECEPTACLES, when the object is a bin, tray...
    pronoun: Literal["it", "that", "other", "this"] | None = None  # resolved from the dialogue
    ordinal: int | None = None  # 1-based; -1 is "last"
    ordinal_axis: OrdinalAxis = "none"  # "second from the left" -> ordinal 2, axis left
    superlative: Literal["closest_to_me", "farthest_from_me", "biggest", "smallest"] | None = None
    relation: Relation | None = None  # "the block left of the cube"
    every: bool = False  # "all the red blocks", "everything"
    favourite: bool = False  # "my favourite block": the profile's favourite fills it in
    entity: int | None = None  # named by its id, as the app shows it ("<obj_2>", "object 2")


class Target(Message):
    """Where an action puts its subject: exactly one of the fields is set."""

    SCHEMA = "tt.Target"

    region: str | None = None  # bus.vocab.REGIONS ("top_left")
    object: ObjectRef | None = None  # on / into this object (a receptacle is an object too)
    relation: Relation | None = None  # left of / next to / between ... an object
    person: bool = False  # to me


class Action(Message):
    """One thing to do; ``subject`` None means "the same as before" (ellipsis)."""

    SCHEMA = "tt.Action"

    verb: Verb
    subject: ObjectRef | None = None
    target: Target | None = None
    said: str = ""
    a_little: bool = False  # push or place "a bit", "slightly": part of the way, not all of it


class Clause(Message):
    """A constraint said with the instruction: "without touching the green block"."""

    SCHEMA = "tt.Clause"

    kind: ClauseKind
    object: ObjectRef | None = None  # no_touch
    said: str = ""


class Question(Message):
    SCHEMA = "tt.Question"

    kind: QuestionKind
    object: ObjectRef | None = None  # what the question is about, when it names something
    said: str = ""
    farthest: bool = False  # a "nearest" question asked the other way ("what's farthest from me")


class Request(Message):
    """The understanding step's reading of one message."""

    SCHEMA = "tt.Request"
    VERSION = REQUEST_VERSION

    text: str  # the message as received
    intent: Intent
    actions: list[Action] = []  # in the order they are to be done
    clauses: list[Clause] = []
    question: Question | None = None
    confidence: float = 1.0  # the intent's probability under the understanding model
    by: Literal["model", "rules"] = "model"  # which reader produced it (rules: the fallback)
