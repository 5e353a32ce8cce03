"""Personalisation: a understood request (bus.request_messages.Request) + the live scene +
the person's profile → the instructions the model plans, each with the goal the physics
must show at its end and the preferences behind it. Instructions use the model's trained
wording (tasks.prompts). Each of the request's actions becomes one or more sub-tasks, in
the order said; "it" in a later action is the object an earlier one moved.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import msgspec

from agents.grounding import describe, listed
from agents.preferences import Profile
from agents.references import PERSON_REGION, resolve
from agents.understanding.lexicon import object_ref
from agents.understanding.tags import words
from bus import preference_values as pv
from bus.profile_messages import Preference, Scenario
from bus.request_messages import Action, Clause, ObjectRef, Relation, Request, Target
from bus.sim_messages import ObjectState, Observation
from tasks import thresholds as T
from tasks import world_view as W
from tasks.goals import (
    CORNERS,
    RELATION_WORDS,
    CenterClear,
    Constraint,
    Goal,
    GraspGoal,
    MaxHeight,
    NoTouch,
    PlaceGoal,
    PointGoal,
    RelativeGoal,
    StackGoal,
    TidyGoal,
    TowerGoal,
    in_corner,
    squatting,
)
from tasks.langtable import best_assignment
from tasks.planning import PLACES
from tasks.prompts import CONSTRAINT_CLAUSES, TEMPLATES, point_text
from tasks.relations import partway_point, target_point, touching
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
STACKING = (StackGoal, TowerGoal)  # goals that put one object on another
UNDO_MOVED_M = 0.03  # an object further than this from where it was has been moved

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


@dataclass(frozen=True)
class Placed:
    """Where a job put its object, for a follow-up that leaves the place out ("now the green
    one too", "do the same with the green one")."""

    verb: str
    region: str | None = None
    object: int | None = None  # the object (or receptacle) it went on or into


@dataclass
class Composition:
    subtasks: list[SubTask]
    used: list[Preference] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # what could not be personalised, and why
    subject: int | None = None  # the last object moved: what "it" means next
    placed: Placed | None = None  # where the last action put it


@dataclass
class Clarify:
    """Two or more objects fit: ask which one."""

    question: str
    role: str  # which reference of the request: "0.subject", "1.target", ...
    candidates: list[ObjectState]


@dataclass
class Cannot:
    reason: str


@dataclass(frozen=True)
class Context:
    """What the dialogue knows before this message: the object "it" means, where the last
    job put things, and the answers to clarifying questions about this request."""

    last: int | None = None
    placed: Placed | None = None
    chosen: dict[str, int] = field(default_factory=dict)


def described(role: str, text: str) -> ObjectRef:
    """A description in words (a preference's "black block", "blue bin") as a reference."""
    return object_ref(role, words(text))


def _with_favourite(
    ref: ObjectRef, profile: Profile
) -> tuple[ObjectRef, Preference | None] | Cannot:
    """ "my favourite block" with the profile's favourite filled in."""
    if not ref.favourite:
        return ref, None
    fav = profile.favourite()
    if fav is None:
        return Cannot(
            'You haven\'t told me your favourite yet. Tell me, e.g. "my favourite colour is green".'
        )
    match fav.value:
        case pv.Favourite(object=str(name)):
            return msgspec.structs.replace(ref, name=name, favourite=False), fav
        case pv.Favourite(attribute="color", value=str(value)):
            return msgspec.structs.replace(ref, color=value, favourite=False), fav
        case pv.Favourite(attribute="shape", value=str(value)):
            return msgspec.structs.replace(ref, shape=value, favourite=False), fav
    return Cannot(f'I don\'t understand which favourite "{fav.words}" names.')


def _objects(
    ref: ObjectRef, obs: Observation, profile: Profile, role: str, last: int | None,
    chosen: dict[str, int], movable: bool,
) -> tuple[list[ObjectState], Preference | None] | Clarify | Cannot:  # fmt: skip
    """Every object ``ref`` describes: one, or all of a group ("all the red blocks")."""
    if role in chosen:
        return [W.by_id(obs, chosen[role])], None
    read = _with_favourite(ref, profile)
    if isinstance(read, Cannot):
        return read
    ref, fav = read
    found = resolve(ref, obs, last)
    if found.unresolved:
        return Cannot(found.unresolved)
    matches = list(found.matches)
    if movable and any(o.kind != "receptacle" for o in matches):
        matches = [o for o in matches if o.kind != "receptacle"]  # a bin is not moved
    if not matches:
        return Cannot(f"I can't see {ref.said or 'that'} on the table.")
    if len(matches) > 1 and not ref.every:
        said = ref.said or "that"
        options = listed(matches, "or")
        return Clarify(f'Which one do you mean by "{said}": {options}?', role, matches)
    return matches, fav


def _one(
    ref: ObjectRef, obs: Observation, profile: Profile, role: str, last: int | None,
    chosen: dict[str, int], movable: bool = False,
) -> tuple[ObjectState, Preference | None] | Clarify | Cannot:  # fmt: skip
    found = _objects(msgspec.structs.replace(ref, every=False), obs, profile, role, last,
                     chosen, movable)  # fmt: skip
    if not isinstance(found, tuple):
        return found
    return found[0][0], found[1]


def _constraints(
    clauses: list[Clause], obs: Observation, profile: Profile, exclude: set[int]
) -> tuple[list[object], list[str], list[Preference], list[str]]:
    """The instruction's constraints, said now or held in the profile: goal predicates, the
    model's clause wording, the preferences they came from, and notes."""
    wanted: list[tuple[Clause, Preference | None]] = [(c, None) for c in clauses]
    for p in profile.constraints():
        match p.value:
            case pv.Constraint(rule=pv.NoTouch(object=name)):
                wanted.append((Clause(kind="no_touch", object=described("AVOID", name)), p))
            case pv.Constraint(rule=pv.MaxHeight()):
                wanted.append((Clause(kind="max_height"), p))
            case pv.Constraint(rule=pv.KeepClear(region="center")):
                wanted.append((Clause(kind="keep_clear"), p))
    predicates, wording, used, notes = [], [], [], []
    for clause, pref in wanted:
        if clause.kind == "no_touch":
            said = clause.object.said if clause.object else "that"
            found = resolve(clause.object, obs) if clause.object else None
            target = found.unique if found else None
            if target is None or target.id in exclude:
                if pref is None:
                    notes.append(f'I can\'t tell which object "{said}" means.')
                continue
            predicates.append(NoTouch(target.id))
            wording.append(CONSTRAINT_CLAUSES["c1"]["train"][0].format(c=target.color))
        elif clause.kind == "max_height":
            predicates.append(MaxHeight())
            wording.append(CONSTRAINT_CLAUSES["c2"]["train"][0])
        else:
            predicates.append(CenterClear())
            wording.append(CONSTRAINT_CLAUSES["c3"]["train"][0])
        if pref is not None:
            used.append(pref)
    return predicates, wording, used, notes


def _with_clauses(base: str, wording: list[str]) -> str:
    """The model was trained on one clause per stack instruction: the first one is worded,
    every one is checked on the physics."""
    return f"{base.rstrip('.?')} {wording[0]}." if wording else base


@dataclass
class _Job:
    """The composition being built, action by action."""

    tasks: list[SubTask] = field(default_factory=list)
    used: list[Preference] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    involved: set[int] = field(default_factory=set)
    last: int | None = None
    placed: Placed | None = None


def compose(
    request: Request,
    obs: Observation,
    profile: Profile,
    infer: Infer,
    context: Context | None = None,
) -> Composition | Clarify | Cannot:
    """The sub-tasks for every action of ``request``, or the one question to ask or the
    reason it cannot be done (nothing runs unless every action composes)."""
    context = context or Context()
    if not request.actions:
        return Cannot("I understood that as an instruction, but not what to do.")
    job = _Job(last=context.last, placed=context.placed)
    groups: list[list[SubTask]] = []  # each action's sub-tasks
    for index, action in enumerate(request.actions):
        before = len(job.tasks)
        failed = _action(index, action, obs, profile, infer, context, job)
        if failed is not None:
            return failed
        groups.append(job.tasks[before:])
    job.tasks, reordered = _stacks_last(_without_needless_picks(groups))
    if reordered:
        job.notes.append(
            "I did the stacking last, after the rest: the model plans far less reliably "
            "once something on the table is stacked, and the end result is the same."
        )
    predicates, wording, from_profile, notes = _constraints(
        request.clauses, obs, profile, job.involved
    )
    limits = [p.height for p in predicates if isinstance(p, MaxHeight)]
    if limits and (tallest := _tallest(job.tasks)) > min(limits):
        return Cannot(
            f"That makes a stack {tallest} high, and you asked me never to stack more than "
            f"{min(limits)} high."
        )
    used = _unique([*job.used, *from_profile])
    for task in job.tasks:
        task.constraints = predicates
        if task.goal.family == STACK_FAMILY:  # the family whose wording takes a clause
            task.instruction = _with_clauses(task.instruction, wording)
            task.budget += 2 if wording else 0
        task.because = _unique([*task.because, *from_profile])
    return Composition(job.tasks, used, [*job.notes, *notes], job.last, job.placed)


def _action(
    index: int, action: Action, obs: Observation, profile: Profile, infer: Infer,
    context: Context, job: _Job,
) -> Clarify | Cannot | None:  # fmt: skip
    """Adds one action's sub-tasks to ``job``; the question or refusal, if it cannot."""
    verb = action.verb
    if verb in ("tidy", "sort"):
        made = _tidy(obs, profile, infer) if verb == "tidy" else _sort(obs, profile)
        if isinstance(made, Cannot):
            return made
        job.tasks += made.subtasks
        job.used += made.used
        job.notes += made.notes
        job.last, job.placed = None, None
        job.involved |= {o.id for o in obs.objects}
        return None
    subjects = _subjects(index, action, obs, profile, context, job)
    if not isinstance(subjects, tuple):
        return subjects
    objs, fav = subjects
    job.used += [fav] if fav else []
    if verb == "tower":
        return _tower(objs, obs, job)
    if verb == "pick":
        if len(objs) > 1:
            return Cannot(f"I can hold one thing at a time, and {len(objs)} fit.")
        (obj,) = objs
        job.tasks.append(SubTask(
            TEMPLATES["p1"]["train"][1].format(e=obj.entity), GraspGoal(obj.id),
            f"pick up {describe(obj)}", T.GRASP_STEP_BUDGET,
        ))  # fmt: skip
        job.involved.add(obj.id)
        job.last = obj.id
        return None
    target = _target(index, action, objs, obs, profile, context, job)
    if target is None or isinstance(target, (Clarify, Cannot)):
        return target
    return None


def _subjects(
    index: int, action: Action, obs: Observation, profile: Profile, context: Context, job: _Job
) -> tuple[list[ObjectState], Preference | None] | Clarify | Cannot:
    """The objects an action moves: its subject, "the same as before" when it names none
    (the object an earlier action or turn moved), all blocks for a tower of everything."""
    ref = action.subject
    if ref is None and action.verb == "tower":
        blocks = W.blocks(obs)
        return (blocks, None) if blocks else Cannot("I can't see any blocks on the table.")
    if ref is None:
        if job.last is None:
            return Cannot("I don't know which object you mean; say which one.")
        return [W.by_id(obs, job.last)], None
    role = f"{index}.subject"
    found = _objects(ref, obs, profile, role, job.last, context.chosen, movable=True)
    if not isinstance(found, tuple):
        return found
    objs, fav = found
    if objs[0].kind == "receptacle":
        return Cannot(f"{describe(objs[0])} is a receptacle; I move things into it, not it.")
    return objs, fav


def _tower(objs: list[ObjectState], obs: Observation, job: _Job) -> Cannot | None:
    """One tower of ``objs``: the block nearest the others is the base, the rest go on it
    one by one, nearest first (the least travel with a block in hand)."""
    blocks = [o for o in objs if o.kind == "block"]
    if len(blocks) < 2:
        return Cannot("A tower needs at least two blocks, and I see fewer that fit.")
    base = min(blocks, key=lambda b: sum(W.distance_xy(b.position, o.position) for o in blocks))
    rest = sorted((b for b in blocks if b.id != base.id),
                  key=lambda b: W.distance_xy(b.position, base.position))  # fmt: skip
    below = base
    for block in rest:
        job.tasks.append(_stack(block, below, under=_under(below.id, obs, job)))
        below = block
    job.involved |= {b.id for b in blocks}
    job.last = below.id
    job.placed = Placed("stack", object=below.id)
    return None


def _target(
    index: int, action: Action, objs: list[ObjectState], obs: Observation, profile: Profile,
    context: Context, job: _Job,
) -> Clarify | Cannot | None:  # fmt: skip
    """Puts ``objs`` where the action says: a region, on or into an object, to the person,
    where the profile says they go, or where the action before put things."""
    target = action.target
    if action.verb == "give" and (target is None or target.person):
        target = Target(region=PERSON_REGION)
    if target is not None and target.relation is not None:
        return _beside(index, action, target.relation, objs, obs, profile, context, job)
    if action.a_little:
        return _partway(index, action, objs, obs, profile, context, job)
    if target is None:
        return _unsaid_target(action, objs, obs, profile, context, job)
    if target.region is not None:
        return _to_region(objs, target.region, obs, job)
    if target.object is None:
        return Cannot(f"I don't know where to put {_said(action.subject)}.")
    found = _one(target.object, obs, profile, f"{index}.target", job.last, context.chosen)
    if not isinstance(found, tuple):
        return found
    dest, fav = found
    job.used += [fav] if fav else []
    return _onto(objs, dest, obs, job)


def _beside(
    index: int, action: Action, rel: Relation, objs: list[ObjectState], obs: Observation,
    profile: Profile, context: Context, job: _Job,
) -> Clarify | Cannot | None:  # fmt: skip
    """Puts the object where it stands in a relation to others ("left of the cube", "between
    the bowl and the apple"): at the free table point tasks.relations picks on the live scene,
    planned by the model as l2's `place … at [x, y]`, judged by the relation itself."""
    words_said = f"{RELATION_WORDS[rel.kind]} {rel.anchor.said or 'the other object'}"
    if rel.kind == "on":
        return _target(index, msgspec.structs.replace(action, target=Target(object=rel.anchor)),
                       objs, obs, profile, context, job)  # fmt: skip
    if rel.kind == "under":
        return Cannot(f"I can't put {_said(action.subject)} {words_said}: I can only put "
                      "things on top of others, not slide them underneath.")  # fmt: skip
    if len(objs) > 1:
        return Cannot(f"I can put one thing {words_said} at a time; say which one.")
    anchors = []
    for n, ref in enumerate((rel.anchor, rel.second)):
        if ref is None:
            continue
        found = _one(ref, obs, profile, f"{index}.anchor{n}", job.last, context.chosen)
        if not isinstance(found, tuple):
            return found
        anchors.append(found[0])
        job.used += [found[1]] if found[1] else []
    subject = objs[0]
    if subject.id in {a.id for a in anchors}:
        return Cannot(f"I can't put {describe(subject)} {words_said}: that is itself.")
    second = anchors[1] if len(anchors) > 1 else None
    point = target_point(rel.kind, subject, anchors[0], obs, second)
    if point is None:
        return Cannot(f"There's no free spot on the table {words_said} for {describe(subject)}.")
    goal = RelativeGoal(subject.id, rel.kind, anchors[0].id, second.id if second else None)
    named = " and ".join(describe(a) for a in anchors)
    summary = f"put {describe(subject)} {RELATION_WORDS[rel.kind]} {named}"
    job.tasks.append(_at_point(subject, point, goal, summary))
    job.involved |= {subject.id} | {a.id for a in anchors}
    job.last = subject.id
    job.placed = None
    return None


def _partway(
    index: int, action: Action, objs: list[ObjectState], obs: Observation, profile: Profile,
    context: Context, job: _Job,
) -> Clarify | Cannot | None:  # fmt: skip
    """ "Nudge it a bit towards the middle": the object moves tasks.relations.partway_point
    towards the region's point or the object said, not all the way, planned by the model as
    l2's `place … at [x, y]` and judged at that point."""
    target = action.target
    if len(objs) > 1:
        return Cannot(f"I move one thing a little at a time; {len(objs)} fit, say which one.")
    (subject,) = objs
    if target is not None and target.person:
        target = Target(region=PERSON_REGION)  # "an inch towards me": the person's edge
    if target is None or (target.region is None and target.object is None):
        return Cannot(f"Which way should I move {describe(subject)} a little? Say a direction, "
                      'e.g. "a bit to the left".')  # fmt: skip
    if target.region is not None:
        toward, keep_off = obs.regions[target.region], 0.0
        where = f"the {_region_said(target.region)}"
    else:
        found = _one(target.object, obs, profile, f"{index}.target", job.last, context.chosen)  # type: ignore[arg-type]
        if not isinstance(found, tuple):
            return found
        anchor, fav = found
        if anchor.id == subject.id:
            return Cannot(f"I can't move {describe(subject)} towards itself.")
        job.used += [fav] if fav else []
        toward, keep_off = anchor.position, touching(anchor, subject)
        where = describe(anchor)
        job.involved.add(anchor.id)
    point = partway_point(subject, toward, obs, keep_off)
    if point is None:
        return Cannot(f"I can't move {describe(subject)} any closer to {where}: it is already "
                      "there, or something is in the way.")  # fmt: skip
    summary = f"move {describe(subject)} a little towards {where}"
    job.tasks.append(_at_point(subject, point, PointGoal(subject.id, tuple(point)), summary))
    job.involved.add(subject.id)
    job.last = subject.id
    job.placed = None
    return None


def _said(ref: ObjectRef | None) -> str:
    return ref.said if ref is not None and ref.said else "it"


def _unsaid_target(
    action: Action, objs: list[ObjectState], obs: Observation, profile: Profile,
    context: Context, job: _Job,
) -> Clarify | Cannot | None:  # fmt: skip
    """No place said: where an earlier action of this message put things; for place, where
    the profile says it goes ("where I like it"); else where the last job put things."""
    placed = job.placed if job.tasks else None
    if placed is None and action.verb == "place" and len(objs) == 1:
        rule = profile.placement_for(objs[0])
        if rule is not None:
            task = _by_rule(objs[0], rule, obs)
            if isinstance(task, Cannot):
                return task
            job.tasks.append(task)
            job.used.append(rule)
            job.involved.add(objs[0].id)
            job.last = objs[0].id
            job.placed = Placed("place", region=_region_of(rule))
            return None
    placed = placed or context.placed
    if placed is not None and placed.object in {o.id for o in obs.objects}:
        return _onto(objs, W.by_id(obs, placed.object), obs, job)
    if placed is not None and placed.region is not None:
        return _to_region(objs, placed.region, obs, job)
    if action.verb == "place" and len(objs) == 1:
        obj = objs[0]
        return Cannot(
            f"You haven't told me where {describe(obj)} goes. Say where, or tell me, e.g. "
            f'"I like {obj.color} things in the top left corner".'
        )
    return Cannot(f"Where should I put {_said(action.subject)}?")


def _to_region(objs: list[ObjectState], region: str, obs: Observation, job: _Job) -> None:
    """The first object in the region, the others stacked on it (a region's point holds one
    block: the sim finds no room for a second within reach of it)."""
    first, *rest = objs
    job.tasks.append(_place(first, region))
    below = first
    for obj in rest:
        job.tasks.append(_stack(obj, below, REGION_WORDS.get(region, region),
                                _under(below.id, obs, job)))  # fmt: skip
        below = obj
    job.involved |= {o.id for o in objs}
    job.last = below.id
    job.placed = Placed("place", region=region)
    return None


def _onto(objs: list[ObjectState], dest: ObjectState, obs: Observation, job: _Job) -> Cannot | None:
    """Into a receptacle (all of them at once: one tidy instruction) or stacked on an object
    (on the top of what already stands on it, on the table or by an earlier action)."""
    if dest.id in {o.id for o in objs}:
        return Cannot("I can't put something on itself.")
    if dest.kind == "receptacle":
        job.tasks.append(_into(objs, dest))
    else:
        below = _top(dest, obs, job, {o.id for o in objs})
        for obj in objs:
            job.tasks.append(_stack(obj, below, under=_under(below.id, obs, job)))
            below = obj
    job.involved |= {o.id for o in objs} | {dest.id}
    job.last = objs[-1].id
    job.placed = Placed("stack" if dest.kind != "receptacle" else "place", object=dest.id)
    return None


def _top(dest: ObjectState, obs: Observation, job: _Job, moving: set[int]) -> ObjectState:
    """The top of the stack on ``dest`` once the job's earlier sub-tasks are done: a thing
    put on ``dest`` goes on whatever stands there and stays there."""
    planned = {t.goal.bottom: t.goal.top for t in job.tasks if isinstance(t.goal, STACKING)}
    leaving = moving | moved_by(job.tasks)
    top = dest
    for _ in range(len(obs.objects)):  # a stack is at most every object high
        above = planned.get(top.id)
        if above is None:
            staying = [o.id for o in W.on_top_of(obs, top.id) if o.id not in leaving]
            if not staying:
                return top
            above = staying[0]
        top = W.by_id(obs, above)
    return top


def moved_by(tasks: list[SubTask]) -> set[int]:
    """The objects ``tasks`` move on purpose (not what the model moves out of their way)."""
    moved: set[int] = set()
    for t in tasks:
        match t.goal:
            case GraspGoal(target=i) | PlaceGoal(target=i) | PointGoal(target=i):
                moved.add(i)
            case StackGoal(top=i) | TowerGoal(top=i) | RelativeGoal(target=i):
                moved.add(i)
            case TidyGoal(placement=placement):
                moved |= set(placement)
    return moved


def _objects_of(tasks: list[SubTask]) -> set[int]:
    """Every object the sub-tasks move or place relative to: a stack's base and a relative
    placement's anchors too (moving one first would change where the other belongs)."""
    ids = moved_by(tasks)
    ids |= {t.goal.bottom for t in tasks if isinstance(t.goal, STACKING)}
    ids |= {
        i
        for t in tasks
        if isinstance(t.goal, RelativeGoal)
        for i in (t.goal.anchor, t.goal.second)
        if i is not None
    }
    return ids | {
        b for t in tasks if isinstance(t.goal, TidyGoal) for b in t.goal.placement.values()
    }


def _stacks_last(groups: list[list[SubTask]]) -> tuple[list[SubTask], bool]:
    """The actions' sub-tasks in the order said, except that actions which share no object
    and build stacks go after those that do not: the shipped model plans badly in a scene
    that already holds a stack (asked to put another block in a corner, it moved the stacked
    one, as seen in issue 13's end-to-end runs), so a move said after a stack would fail
    where the same move said first succeeds."""
    flat = [t for g in groups for t in g]
    touched = [_objects_of(g) for g in groups]
    independent = all(not (a & b) for i, a in enumerate(touched) for b in touched[i + 1 :])
    if len(groups) < 2 or not independent:
        return flat, False
    stacks = [any(isinstance(t.goal, STACKING) for t in g) for g in groups]
    order = sorted(range(len(groups)), key=lambda i: stacks[i])  # stable: said order kept
    return [t for i in order for t in groups[i]], order != list(range(len(groups)))


def _without_needless_picks(groups: list[list[SubTask]]) -> list[list[SubTask]]:
    """ "grab X and put it on Y" is putting X on Y: a pick that a later action's move of
    the same object starts anyway is dropped (holding it, the model would pick again)."""
    kept = []
    for i, group in enumerate(groups):
        later = moved_by([t for g in groups[i + 1 :] for t in g])
        group = [t for t in group if not (isinstance(t.goal, GraspGoal) and t.goal.target in later)]
        if group:
            kept.append(group)
    return kept


def _tallest(tasks: list[SubTask]) -> int:
    """The height of the tallest stack the sub-tasks build (1: nothing stacked)."""
    below = {t.goal.top: t.goal.bottom for t in tasks if isinstance(t.goal, STACKING)}

    def height(i: int) -> int:
        return 1 + height(below[i]) if i in below else 1

    towers = [len(t.goal.ids) for t in tasks if isinstance(t.goal, TowerGoal)]
    return max([1, *towers, *(height(i) for i in below)])


def undo(initial: Observation, now: Observation) -> Composition | Cannot:
    """Put back what the last job moved: on the object it was on, in the named spot (corner,
    edge, centre) it was in, or else at the table point it stood at (the model's l2)."""
    tasks = []
    current = {o.id: o for o in now.objects}
    # what stood on the table goes back first, so what stood on it has its base again
    for before in sorted(initial.objects, key=lambda o: (o.resting_on is not None, o.id)):
        after = current.get(before.id)
        if after is None or before.kind == "receptacle":
            continue
        if W.distance_xy(before.position, after.position) <= UNDO_MOVED_M and not after.in_gripper:
            continue
        if before.resting_on is not None and before.resting_on in current:
            task = _stack(after, current[before.resting_on])
            task.summary = f"put {describe(after)} back on {describe(current[before.resting_on])}"
            tasks.append(task)
            continue
        spots = [r for r in initial.regions if PlaceGoal(before.id, r).holds(initial)]
        if spots:
            spot = min(spots, key=lambda r: W.distance_xy(before.position, initial.regions[r]))
            task = _place(after, spot)
            where = REGION_WORDS.get(spot, spot)
            task.summary = f"put {describe(after)} back in the {where}, where it was"
            tasks.append(task)
            continue
        point = (round(before.position[0], 2), round(before.position[1], 2))
        tasks.append(
            _at_point(after, point, PointGoal(after.id, point),
                      f"put {describe(after)} back where it was, at {point_text(point)}")
        )  # fmt: skip
    if not tasks:
        return Cannot("Nothing has moved since the last job; there is nothing to put back.")
    return Composition(tasks, [], [])


def reaimed(task: SubTask, obs: Observation) -> SubTask | str:
    """A relative placement aimed again at the scene it starts from (an earlier sub-task of
    the job may have moved its anchor or taken its point); why not, when no spot is free
    now. Any other sub-task is returned as it is."""
    goal = task.goal
    if not isinstance(goal, RelativeGoal):
        return task
    subject, anchor = W.by_id(obs, goal.target), W.by_id(obs, goal.anchor)
    second = W.by_id(obs, goal.second) if goal.second is not None else None
    point = target_point(goal.relation, subject, anchor, obs, second)
    if point is None:
        return f"there was no free spot left to {task.summary}"
    aimed = _at_point(subject, point, goal, task.summary)
    return dataclasses.replace(task, instruction=aimed.instruction)


def _at_point(obj: ObjectState, point, goal: Goal, summary: str) -> SubTask:
    """``obj`` at a table point: the model's l2 family, `place … at [x, y]`."""
    text = TEMPLATES["l2"]["train"][0].format(e=obj.entity, point=point_text(point))
    return SubTask(text, goal, summary, T.PLACE_STEP_BUDGET)


def _region_said(region: str) -> str:
    """A region as the model's instructions and the replies say it ("top left corner")."""
    return REGION_WORDS.get(region, region.replace("_", " "))


def _place(obj: ObjectState, region: str) -> SubTask:
    place = _region_said(region)
    text = TEMPLATES["l1"]["train"][0].format(e=obj.entity, place=place)
    return SubTask(
        text, PlaceGoal(obj.id, region), f"put {describe(obj)} in the {place}", T.PLACE_STEP_BUDGET
    )


def _stack(
    obj: ObjectState, bottom: ObjectState, where: str = "", under: tuple[int, ...] = ()
) -> SubTask:
    """``obj`` on ``bottom``; ``under`` is what ``bottom`` stands on (bottom first), which
    must still stand when it is done, unless ``obj`` is in it: then ``obj`` comes out from
    under ``bottom``, and that stack cannot stand (red on blue, with blue on the red)."""
    if obj.id in under:
        under = ()
    text = TEMPLATES["p2"]["train"][1].format(a=obj.entity, b=bottom.entity)
    summary = f"stack {describe(obj)} on {describe(bottom)}" + (f" in the {where}" if where else "")
    goal = TowerGoal((*under, bottom.id, obj.id)) if under else StackGoal(obj.id, bottom.id)
    return SubTask(text, goal, summary, T.STACK_STEP_BUDGET)


def _under(bottom: int, obs: Observation, job: _Job) -> tuple[int, ...]:
    """What ``bottom`` will stand on once the job's earlier sub-tasks are done, bottom first."""
    planned = {t.goal.top: t.goal.bottom for t in job.tasks if isinstance(t.goal, STACKING)}
    moved = moved_by(job.tasks)
    chain: list[int] = []
    at = bottom
    for _ in range(len(obs.objects)):
        below = planned.get(at)
        if below is None and at not in moved:
            below = W.by_id(obs, at).resting_on
        if below is None:
            break
        chain.insert(0, below)
        at = below
    return tuple(chain)


def _sort(obs: Observation, profile: Profile) -> Composition | Cannot:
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
    return Composition(tasks, _unique(list(because.values())))


def _into(objs: list[ObjectState], bin_: ObjectState) -> SubTask:
    """One tidy instruction puts every object in the bin ("fruit go in the blue bin")."""
    groups = list(dict.fromkeys(PLURAL.get(o.category, o.name) for o in objs))
    rules = ", ".join(f"{g} go in the {bin_.color} {bin_.shape}" for g in groups)
    text = TEMPLATES["ty"]["train"][0].format(rules=rules)
    return SubTask(
        text,
        TidyGoal({o.id: bin_.id for o in objs}, {}),
        f"put {', '.join(describe(o) for o in objs)} in {describe(bin_)}",
        T.TIDY_STEP_BUDGET_PER_OBJECT * len(objs) + 2,
    )


def _receptacle(name: str, obs: Observation) -> ObjectState | None:
    found = resolve(described("DEST", name), obs).unique
    return found if found is not None and found.kind == "receptacle" else None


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
        task = _into([obj], bin_)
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
