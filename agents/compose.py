"""Personalisation: a parsed request + the live scene + the person's profile → the
instructions the model plans, each with the goal the physics must show at its end and the
preferences behind it. Instructions use the model's trained wording (tasks.prompts).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field

from agents.grounding import Grounding, describe, ground
from agents.preferences import Profile
from agents.requests import Clause, Request
from bus import preference_values as pv
from bus.profile_messages import Preference, Scenario
from bus.sim_messages import ObjectState, Observation
from tasks import thresholds as T
from tasks import world_view as W
from tasks.goals import (
    CORNERS,
    CenterClear,
    Constraint,
    Goal,
    GraspGoal,
    MaxHeight,
    NoTouch,
    PlaceGoal,
    StackGoal,
    TidyGoal,
    in_corner,
    squatting,
)
from tasks.langtable import best_assignment
from tasks.planning import PLACES
from tasks.prompts import CONSTRAINT_CLAUSES, TEMPLATES
from tasks.tidy import PLURAL

REGION_WORDS = {
    **PLACES,
    "top": "top edge of the table",
    "bottom": "bottom edge of the table",
    "left": "left side of the table",
    "right": "right side of the table",
}
DEFAULT_BUDGET = 10
STACK_FAMILY = StackGoal.family
FAVOURITE_RE = re.compile(r"\bmy (favourite|favorite|fave)( one| block| thing| object)?\b")

# Infer(scenario) → receptacle name per unseen object (the profiles inference API)
Infer = Callable[[Scenario], list[list[str]]]


@dataclass
class SubTask:
    """One instruction for the model, closed loop, and what must hold when it is done."""

    instruction: str
    goal: Goal  # what the physics must show at the end (tasks.goals)
    summary: str  # for the person: "put the red cube (<obj_1>) in the top left corner"
    budget: int = DEFAULT_BUDGET
    constraints: list[Constraint] = field(default_factory=list)  # checked throughout
    because: list[Preference] = field(default_factory=list)


@dataclass
class Composition:
    subtasks: list[SubTask]
    used: list[Preference] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # what could not be personalised, and why


@dataclass
class Clarify:
    """Two or more objects fit: ask which one."""

    question: str
    role: str  # "subject" | "target"
    candidates: list[ObjectState]


@dataclass
class Cannot:
    reason: str


def _clarify(g: Grounding, role: str) -> Clarify:
    listed = ", ".join(describe(o) for o in g.matches[:-1]) + f" or {describe(g.matches[-1])}"
    return Clarify(f'Which one do you mean by "{g.phrase}": {listed}?', role, list(g.matches))


def _favourite_phrase(phrase: str, profile: Profile) -> tuple[str, Preference | None] | Cannot:
    if not FAVOURITE_RE.search(phrase):
        return phrase, None
    fav = profile.favourite()
    if fav is None:
        return Cannot(
            'You haven\'t told me your favourite yet. Tell me, e.g. "my favourite colour is green".'
        )
    match fav.value:
        case pv.Favourite(object=str(name)):
            return FAVOURITE_RE.sub(f"the {name}", phrase), fav
        case pv.Favourite(attribute=attribute, value=str(value)):
            noun = "block" if attribute == "color" else ""
            return FAVOURITE_RE.sub(f"the {value} {noun}".strip(), phrase), fav
    return Cannot(f'I don\'t understand which favourite "{fav.words}" names.')


def resolve(
    phrase: str,
    obs: Observation,
    profile: Profile,
    role: str,
    last: int | None,
    chosen: dict[str, int],
) -> tuple[ObjectState, Preference | None] | Clarify | Cannot:
    """One object for ``phrase``; ``chosen`` holds answers to earlier clarifying questions."""
    if role in chosen:
        return W.by_id(obs, chosen[role]), None
    resolved = _favourite_phrase(phrase, profile)
    if isinstance(resolved, Cannot):
        return resolved
    text, fav = resolved
    g = ground(text, obs, last)
    if g.ambiguous:
        return _clarify(g, role)
    if g.unique is None:
        return Cannot(
            f"I can't see {text} on the table."
            if g.words
            else f'I don\'t know which object "{text}" means.'
        )
    return g.unique, fav


def _constraints(
    clauses: list[Clause], obs: Observation, profile: Profile, exclude: set[int]
) -> tuple[list[object], list[str], list[Preference], list[str]]:
    """The instruction's constraints, said now or held in the profile: goal predicates, the
    model's clause wording, the preferences they came from, and notes."""
    wanted: list[tuple[Clause, Preference | None]] = [(c, None) for c in clauses]
    for p in profile.constraints():
        match p.value:
            case pv.Constraint(rule=pv.NoTouch(object=name)):
                wanted.append((Clause("no_touch", name), p))
            case pv.Constraint(rule=pv.MaxHeight()):
                wanted.append((Clause("max_height"), p))
            case pv.Constraint(rule=pv.KeepClear(region="center")):
                wanted.append((Clause("keep_clear"), p))
    predicates, words, used, notes = [], [], [], []
    for clause, pref in wanted:
        if clause.kind == "no_touch":
            g = ground(clause.object, obs)
            target = g.unique
            if target is None or target.id in exclude:
                if pref is None:
                    notes.append(f'I can\'t tell which object "{clause.object}" means.')
                continue
            predicates.append(NoTouch(target.id))
            words.append(CONSTRAINT_CLAUSES["c1"]["train"][0].format(c=target.color))
        elif clause.kind == "max_height":
            predicates.append(MaxHeight())
            words.append(CONSTRAINT_CLAUSES["c2"]["train"][0])
        else:
            predicates.append(CenterClear())
            words.append(CONSTRAINT_CLAUSES["c3"]["train"][0])
        if pref is not None:
            used.append(pref)
    return predicates, words, used, notes


def _with_clauses(base: str, words: list[str]) -> str:
    """The model was trained on one clause per stack instruction: the first one is worded,
    every one is checked on the physics."""
    return f"{base.rstrip('.?')} {words[0]}." if words else base


def compose(
    request: Request,
    obs: Observation,
    profile: Profile,
    infer: Infer,
    last: int | None = None,
    chosen: dict[str, int] | None = None,
) -> Composition | Clarify | Cannot:
    chosen = chosen or {}
    action = request.action
    if action == "tidy":
        return _tidy(obs, profile, infer)
    if action == "sort":
        sort = _sort(obs, profile)
        if isinstance(sort, Cannot):
            return sort
        tasks, used = sort
        return _finish(tasks, used, request, obs, profile, {o.id for o in W.blocks(obs)})
    subject = resolve(request.subject, obs, profile, "subject", last, chosen)
    if not isinstance(subject, tuple):
        return subject
    obj, fav = subject
    used = [fav] if fav else []
    if obj.kind == "receptacle" and action != "grasp":
        return Cannot(f"{describe(obj)} is a receptacle; I move things into it, not it.")
    if action == "grasp":
        task = SubTask(
            TEMPLATES["p1"]["train"][1].format(e=obj.entity),
            GraspGoal(obj.id),
            f"pick up {describe(obj)}",
            T.GRASP_STEP_BUDGET,
        )
        return _finish([task], used, request, obs, profile, {obj.id})
    if action == "stack":
        target = resolve(request.target, obs, profile, "target", obj.id, chosen)
        if not isinstance(target, tuple):
            return target
        bottom, fav2 = target
        if bottom.id == obj.id:
            return Cannot("I can't stack something on itself.")
        used += [fav2] if fav2 else []
        task = _stack(obj, bottom)
        return _finish([task], used, request, obs, profile, {obj.id, bottom.id})
    if action == "place":
        return _finish([_place(obj, request.region)], used, request, obs, profile, {obj.id})
    if action == "put_in":
        target = resolve(request.target, obs, profile, "target", obj.id, chosen)
        if not isinstance(target, tuple):
            return target
        bin_, _ = target
        if bin_.kind != "receptacle":
            return Cannot(f"{describe(bin_)} is not a bin or a tray.")
        task = _into(obj, bin_)
        return _finish([task], used, request, obs, profile, {obj.id})
    # place_preferred: where the profile says this object goes
    rule = profile.placement_for(obj)
    if rule is None:
        return Cannot(
            f"You haven't told me where {describe(obj)} goes. Tell me, e.g. \"I like "
            f'{obj.color} things in the top left corner".'
        )
    task = _by_rule(obj, rule, obs)
    if isinstance(task, Cannot):
        return task
    return _finish([task], [*used, rule], request, obs, profile, {obj.id})


def _finish(
    tasks: list[SubTask],
    used: list[Preference],
    request: Request,
    obs: Observation,
    profile: Profile,
    involved: set[int],
) -> Composition:
    predicates, words, from_profile, notes = _constraints(request.clauses, obs, profile, involved)
    for task in tasks:
        task.constraints = predicates
        if task.goal.family == STACK_FAMILY:  # the family whose wording takes a clause
            task.instruction = _with_clauses(task.instruction, words)
            task.budget += 2 if words else 0
        task.because = _unique([*task.because, *used, *from_profile])
    return Composition(tasks, _unique([*used, *from_profile]), notes)


def _place(obj: ObjectState, region: str) -> SubTask:
    place = REGION_WORDS.get(region, region.replace("_", " "))
    text = TEMPLATES["l1"]["train"][0].format(e=obj.entity, place=place)
    return SubTask(
        text, PlaceGoal(obj.id, region), f"put {describe(obj)} in the {place}", T.PLACE_STEP_BUDGET
    )


def _stack(obj: ObjectState, bottom: ObjectState, where: str = "") -> SubTask:
    text = TEMPLATES["p2"]["train"][1].format(a=obj.entity, b=bottom.entity)
    summary = f"stack {describe(obj)} on {describe(bottom)}" + (f" in the {where}" if where else "")
    return SubTask(text, StackGoal(obj.id, bottom.id), summary, T.STACK_STEP_BUDGET)


def _sort(obs: Observation, profile: Profile) -> tuple[list[SubTask], list[Preference]] | Cannot:
    """Sorting by colour into corners as one instruction per block: the first block of a
    colour is placed in its corner, the others stacked on it (a corner holds one block:
    the sim finds no room for a second within reach of the point). The model places in a
    named corner and stacks far more reliably than it sorts from the one sentence (l1, p2
    against t2 in docs/MODEL.md). A colour the person has put in a corner keeps it; the
    rest take the free corners nearest their blocks. Blocks sitting in another colour's
    corner go first, so every corner has room for its own."""
    blocks = W.blocks(obs)
    colors = sorted({o.color for o in blocks})
    if not colors or len(colors) > len(CORNERS):
        return Cannot("Sorting into corners needs one to four block colours on the table.")
    corners: dict[str, str] = {}
    because: dict[str, Preference] = {}
    for color in colors:
        rules = [r for o in W.with_color(obs, color) if (r := profile.placement_for(o))]
        region = _region_of(rules[0]) if rules else None
        if region in CORNERS and region not in corners.values():
            corners[color], because[color] = region, rules[0]
    free = tuple(c for c in CORNERS if c not in corners.values())
    corners |= best_assignment(obs, [c for c in colors if c not in corners], free)

    def off(o: ObjectState) -> float:
        return W.distance_xy(o.position, obs.regions[corners[o.color]])

    def settled(o: ObjectState) -> bool:
        return in_corner(obs, o, corners[o.color])

    if all(settled(o) for o in blocks):
        return Cannot("The blocks are already sorted by colour into corners.")
    piles: dict[str, ObjectState] = {  # the block already in its corner, per colour
        o.color: o for o in sorted(blocks, key=off, reverse=True) if settled(o)
    }
    tasks = []
    for o in sorted(blocks, key=lambda o: (not squatting(obs, o, corners), off(o))):
        if settled(o):
            continue
        corner = corners[o.color]
        if (base := piles.get(o.color)) is None:
            task = _place(o, corner)
        else:
            task = _stack(o, base, REGION_WORDS[corner])
        task.because = [because[o.color]] if o.color in because else []
        piles[o.color] = o
        tasks.append(task)
    return tasks, _unique(list(because.values()))


def _into(obj: ObjectState, bin_: ObjectState) -> SubTask:
    group = PLURAL.get(obj.category, obj.name)
    rules = f"{group} go in the {bin_.color} {bin_.shape}"
    text = TEMPLATES["ty"]["train"][0].format(rules=rules)
    return SubTask(
        text,
        TidyGoal({obj.id: bin_.id}, {}),
        f"put {describe(obj)} in {describe(bin_)}",
        T.TIDY_STEP_BUDGET_PER_OBJECT + 2,
    )


def _receptacle(name: str, obs: Observation) -> ObjectState | None:
    g = ground(name, obs)
    return g.unique if g.unique is not None and g.unique.kind == "receptacle" else None


def _region_of(rule: Preference) -> str | None:
    """The table region a placement rule puts things in (None: a receptacle)."""
    return rule.value.target.region if isinstance(rule.value, pv.Placement) else None


def _receptacle_of(rule: Preference) -> str | None:
    """The receptacle a placement rule puts things in (None: a region)."""
    return rule.value.target.receptacle if isinstance(rule.value, pv.Placement) else None


def _by_rule(obj: ObjectState, rule: Preference, obs: Observation) -> SubTask | Cannot:
    if (region := _region_of(rule)) is not None:
        task = _place(obj, region)
    elif (name := _receptacle_of(rule)) is not None:
        bin_ = _receptacle(name, obs)
        if bin_ is None:
            return Cannot(
                f"You want {describe(obj)} in the {name}, but I can't see one on the table."
            )
        task = _into(obj, bin_)
    else:
        return Cannot(f'I don\'t understand where "{rule.words}" puts things.')
    task.because = [rule]
    return task


def _tidy(obs: Observation, profile: Profile, infer: Infer) -> Composition | Cannot:
    """Every loose object to where the person wants it: a rule that fits it, else the
    profiles inference from what is known (seen and ruled objects → unseen ones)."""
    movable = [o for o in obs.objects if o.kind != "receptacle"]
    bins = [o for o in obs.objects if o.kind == "receptacle"]
    ruled: dict[int, Preference] = {}
    for o in movable:
        p = profile.placement_for(o)
        if p is not None:
            ruled[o.id] = p
    placements: dict[int, ObjectState] = {}
    regions: dict[int, str] = {}
    because: dict[int, list[Preference]] = {}
    notes: list[str] = []
    for o in movable:
        if o.id not in ruled:
            continue
        because[o.id] = [ruled[o.id]]
        if (region := _region_of(ruled[o.id])) is not None:
            regions[o.id] = region
        elif (name := _receptacle_of(ruled[o.id])) is not None and (
            bin_ := _receptacle(name, obs)
        ) is not None:
            placements[o.id] = bin_
    unseen = [o for o in movable if o.id not in ruled and o.kind == "object"]
    if unseen and bins:
        seen = [[W.by_id(obs, i).name, f"{b.color} {b.shape}"] for i, b in placements.items()]
        answer = infer(
            Scenario([f"{b.color} {b.shape}" for b in bins], seen, [o.name for o in unseen])
        )
        for o, (_, place) in zip(unseen, answer, strict=True):
            bin_ = _receptacle(place, obs)
            if bin_ is not None:
                placements[o.id] = bin_
                because[o.id] = [ruled[i] for i in placements if i in ruled][:2]
                notes.append(
                    f"I guessed {describe(o)} goes in {describe(bin_)} from what you've "
                    "told me about the others."
                )
    left = [o for o in movable if o.id not in placements and o.id not in regions]
    if left:
        notes.append(
            "I left "
            + ", ".join(describe(o) for o in left)
            + " where "
            + ("it is" if len(left) == 1 else "they are")
            + ": nothing you've told me says where it goes."
        )
    tasks: list[SubTask] = []
    if placements:
        groups: dict[str, ObjectState] = {}
        for i, b in placements.items():
            groups.setdefault(PLURAL.get(W.by_id(obs, i).category, W.by_id(obs, i).name), b)
        rules = ", ".join(f"{g} go in the {b.color} {b.shape}" for g, b in groups.items())
        text = TEMPLATES["ty"]["train"][0].format(rules=rules)
        goal = TidyGoal({i: b.id for i, b in placements.items()}, {})
        tasks.append(
            SubTask(
                text,
                goal,
                "tidy "
                + ", ".join(describe(W.by_id(obs, i)) for i in placements)
                + " into the bins",
                T.TIDY_STEP_BUDGET_PER_OBJECT * len(placements),
                because=_unique([p for i in placements for p in because.get(i, [])]),
            )
        )
    for i, region in regions.items():
        task = _place(W.by_id(obs, i), region)
        task.because = because[i]
        tasks.append(task)
    if not tasks:
        return Cannot(
            "I don't know where anything on the table goes yet. Tell me, e.g. "
            '"fruit goes in the blue bin" or "I like red things top left".'
        )
    return Composition(tasks, _unique([p for t in tasks for p in t.because]), notes)


def _unique(prefs: list[Preference]) -> list[Preference]:
    seen: dict[int, Preference] = {}
    for p in prefs:
        seen.setdefault(p.id, p)
    return list(seen.values())
