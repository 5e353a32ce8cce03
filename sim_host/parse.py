"""Skill strings to structured skills.

Grammar (case and extra spaces ignored; ``<obj_N>`` is an entity token, N counting from 1)::

    pick <obj>                 (also: pick up <obj>, grasp <obj>)
    place <obj> on <obj>       (also: put ...; place <obj> on the table)
    place <obj> in <obj>       (also: into)
    place <obj> at <region>    (top_left, "the top left corner", center, ...)
    place <obj> at [x, y]
    push <obj> to <obj> | <region> | [x, y]

Anything else raises ValueError naming the part that is wrong.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from sim_host.regions import normalize_region

ENTITY_RE = re.compile(r"^<obj_(\d+)>$")
_POINT_RE = re.compile(r"^[\[(]?\s*(-?\d+(?:\.\d*)?)\s*[, ]\s*(-?\d+(?:\.\d*)?)\s*[\])]?$")
_VERBS = {"pick": "pick", "grasp": "pick", "place": "place", "put": "place", "push": "push"}
_TABLE_WORDS = ("table", "the table")


@dataclass(frozen=True)
class Skill:
    """A parsed skill. ``relation`` is 'on', 'in', 'at' or 'to' (None for pick)."""

    verb: str
    obj: int
    relation: str | None = None
    target: int | None = None  # another object
    region: str | None = None  # a named region
    point: tuple[float, float] | None = None  # an explicit [x, y]
    table: bool = False  # 'place <obj> on the table'

    def describe(self) -> str:
        """The canonical text form of the skill."""
        head = f"{self.verb} {entity(self.obj)}"
        if self.relation is None:
            return head
        if self.target is not None:
            where = entity(self.target)
        elif self.region is not None:
            where = self.region
        elif self.point is not None:
            where = f"[{self.point[0]:.3f}, {self.point[1]:.3f}]"
        else:
            where = "the table"
        return f"{head} {self.relation} {where}"


def entity(obj: int) -> str:
    return f"<obj_{obj}>"


def _object(token: str, text: str, n_objects: int | None) -> int:
    match = ENTITY_RE.match(token)
    if not match:
        raise ValueError(f"expected an object like <obj_2>, got {token!r} in {text!r}")
    obj = int(match.group(1))
    if obj < 1 or (n_objects is not None and obj > n_objects):
        known = f"<obj_1> to <obj_{n_objects}>" if n_objects else "no objects"
        raise ValueError(f"unknown object {token} in {text!r} (this scene has {known})")
    return obj


def _place_or_point(words: str, text: str) -> tuple[str | None, tuple[float, float] | None]:
    point = _POINT_RE.match(words)
    if point:
        return None, (float(point.group(1)), float(point.group(2)))
    try:
        return normalize_region(words), None
    except ValueError as error:
        raise ValueError(f"{error} in {text!r}") from None


def parse_skill(text: str, n_objects: int | None = None) -> Skill:
    """Parse ``text``; with ``n_objects``, entity tokens beyond it are rejected."""
    clean = " ".join(text.strip().lower().rstrip(".").split())
    if not clean:
        raise ValueError("empty skill text")
    verb_word, _, rest = clean.partition(" ")
    verb = _VERBS.get(verb_word)
    if verb is None:
        raise ValueError(f"unknown skill {verb_word!r} in {text!r} (known: pick, place, push)")
    if verb == "pick" and rest.startswith("up "):
        rest = rest[3:]
    obj_token, _, tail = rest.partition(" ")
    if not obj_token:
        raise ValueError(f"{verb} needs an object like <obj_2> in {text!r}")
    obj = _object(obj_token, text, n_objects)
    if verb == "pick":
        if tail:
            raise ValueError(f"unexpected {tail!r} after {obj_token} in {text!r}")
        return Skill("pick", obj)
    relation, _, where = tail.partition(" ")
    relation = "in" if relation == "into" else relation
    allowed = ("on", "in", "at") if verb == "place" else ("to",)
    if relation not in allowed:
        expected = " or ".join(repr(a) for a in allowed)
        shown = repr(relation) if relation else "nothing"
        raise ValueError(f"{verb} needs {expected} after {obj_token}, got {shown} in {text!r}")
    if not where:
        raise ValueError(f"{verb} {obj_token} {relation} needs a target in {text!r}")
    if where.startswith("<"):
        target = _object(where, text, n_objects)
        return Skill(verb, obj, relation, target=target)
    if relation == "on":
        if where in _TABLE_WORDS:
            return Skill(verb, obj, relation, table=True)
        raise ValueError(f"place on needs an object or 'the table', got {where!r} in {text!r}")
    if relation == "in":
        raise ValueError(f"place in needs a receptacle like <obj_5>, got {where!r} in {text!r}")
    region, point = _place_or_point(where, text)
    return Skill(verb, obj, relation, region=region, point=point)
