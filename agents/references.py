"""Which objects a structured description means in the live scene (issue 13's "ground").

The understanding step writes object references as descriptions (bus.request_messages
ObjectRef: colour, shape, size, name, category, receptacle, a pronoun, an ordinal along an
axis, a superlative, a relation to another object, "all of them"); this module finds the
objects of the observation that fit, in a stable order. Whether one object or several is
what the caller needs (and so whether to ask "which one?") is the caller's call. The person
sits at the table's -y edge (the bottom of the map): "in front of" is towards them,
"behind" away, "closest to me" nearest that edge.
"""

from __future__ import annotations

from dataclasses import dataclass

from bus.request_messages import ObjectRef, Relation
from bus.sim_messages import ObjectState, Observation
from tasks import world_view as W
from tasks.relations import relation_holds

PERSON_REGION = "bottom"  # the person's edge of the table
SIZE_ORDER = {"small": 0, "medium": 1, "large": 2}


class Matches:
    """What a description fits: one object (``unique``), several (``ambiguous``) or none."""

    matches: tuple[ObjectState, ...]

    @property
    def unique(self) -> ObjectState | None:
        return self.matches[0] if len(self.matches) == 1 else None

    @property
    def ambiguous(self) -> bool:
        return len(self.matches) > 1


@dataclass(frozen=True)
class Found(Matches):
    """The objects a reference fits; ``unresolved`` says why none could be, in words."""

    matches: tuple[ObjectState, ...] = ()
    unresolved: str = ""


def _fits(ref: ObjectRef, o: ObjectState) -> bool:
    if ref.entity is not None and o.id != ref.entity:
        return False
    if ref.color is not None and o.color != ref.color:
        return False
    if ref.shape is not None and (o.kind != "block" or ref.shape not in ("block", o.shape)):
        return False  # "block" is any block
    if ref.size is not None and o.size != ref.size:
        return False
    if ref.name is not None and ref.name not in o.name and o.name not in ref.name:
        return False
    any_block = ref.category == "block" and o.kind == "block"
    if ref.category is not None and o.category != ref.category and not any_block:
        return False
    return ref.receptacle is None or (o.kind == "receptacle" and o.shape == ref.receptacle)


def _axis_key(axis: str):
    return {
        "left": lambda o: o.position[0],
        "right": lambda o: -o.position[0],
        "front": lambda o: o.position[1],
        "back": lambda o: -o.position[1],
    }[axis]


def resolve(ref: ObjectRef, obs: Observation, last: int | None = None) -> Found:
    """The objects ``ref`` describes. ``last`` is the object the dialogue last named (what
    "it" means); "the other one" is the one fitting the rest of the description that is
    not ``last``."""
    if ref.pronoun in ("it", "that", "this") and not _describes(ref):
        if last is None or last not in {o.id for o in obs.objects}:
            return Found(unresolved=f'I don\'t know what "{ref.said or ref.pronoun}" refers to.')
        return Found((W.by_id(obs, last),))
    candidates = [o for o in sorted(obs.objects, key=lambda o: o.id) if _fits(ref, o)]
    if ref.pronoun == "other" and last is not None:
        candidates = [o for o in candidates if o.id != last]
    if ref.relation is not None:
        anchors = _anchors(ref.relation, obs, last)
        if isinstance(anchors, Found):
            return anchors
        a, b = anchors
        candidates = [
            o
            for o in candidates
            if o.id not in (a.id, b.id if b else None)
            and relation_holds(ref.relation.kind, o, a, b)
        ]
    if ref.superlative is not None and candidates:
        candidates = [_superlative(ref.superlative, candidates, obs)]
    if ref.ordinal is not None and candidates:
        axis = ref.ordinal_axis if ref.ordinal_axis != "none" else "left"
        ordered = sorted(candidates, key=_axis_key(axis))
        index = ref.ordinal - 1 if ref.ordinal > 0 else ref.ordinal
        if not -len(ordered) <= index < len(ordered):
            return Found(unresolved=f'I only see {len(ordered)} that fit "{ref.said}".')
        candidates = [ordered[index]]
    return Found(tuple(candidates))


def _describes(ref: ObjectRef) -> bool:
    """The reference says more than a pronoun ("that red one")."""
    return any(
        v is not None for v in (ref.color, ref.shape, ref.size, ref.name, ref.category,
                                ref.receptacle, ref.relation, ref.ordinal, ref.superlative,
                                ref.entity)
    )  # fmt: skip


def _anchors(
    rel: Relation, obs: Observation, last: int | None
) -> tuple[ObjectState, ObjectState | None] | Found:
    first = resolve(rel.anchor, obs, last)
    if first.unique is None:
        return _not_one(rel.anchor, first)
    if rel.kind != "between":
        return first.unique, None
    if rel.second is None:
        return Found(unresolved='"between" needs two objects.')
    second = resolve(rel.second, obs, last)
    if second.unique is None:
        return _not_one(rel.second, second)
    return first.unique, second.unique


def _not_one(ref: ObjectRef, found: Found) -> Found:
    if found.unresolved:
        return found
    words = ref.said or "that"
    if found.ambiguous:
        return Found(unresolved=f'More than one object fits "{words}".')
    return Found(unresolved=f"I can't see {words} on the table.")


def _superlative(kind: str, candidates: list[ObjectState], obs: Observation) -> ObjectState:
    person = obs.regions[PERSON_REGION]
    if kind == "closest_to_me":
        return min(candidates, key=lambda o: W.distance_xy(o.position, person))
    if kind == "farthest_from_me":
        return max(candidates, key=lambda o: W.distance_xy(o.position, person))
    volume = {o.id: o.half_extents[0] * o.half_extents[1] * o.half_extents[2] for o in candidates}
    if kind == "biggest":
        return max(candidates, key=lambda o: volume[o.id])
    return min(candidates, key=lambda o: volume[o.id])
