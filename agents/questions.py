"""Questions about the scene. The model answers what it was trained to (PaLM-E's embodied
QA: colour, position, relations, feasibility, affordance), with the person's object phrases
turned into entity tokens; "what do you see?" and "where is X?" are read off the
observation itself, and the reply says so. Any other question is not put to the model,
which would answer it in the words of a family it knows ("No", "Red") without being able
to back it: the reply says so and lists what can be asked."""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

from agents.grounding import describe, ground, listed
from agents.intents import understand as rules_understand
from agents.references import PERSON_REGION, resolve
from bus.request_messages import ObjectRef, Question, Request
from bus.sim_messages import ObjectState, Observation
from tasks import world_view as W
from tasks.mobile import pickable

COLOUR_Q = re.compile(r"^what colou?r is (?P<x>.+?)\??$")
PICKABLE_Q = re.compile(
    r"^(can you|could you|is it possible to) (pick|grasp|grab)( up)? (?P<x>.+?)( up)?"
    r"( here| now| right now)?\??$"
)
SEE_Q = re.compile(
    r"^what (do you see|is on the table|objects are there|is there)|^describe the (scene|table)"
)
WH_IS_RE = re.compile(r"\b(what|where|who|which|how)'s\b")  # "where's" reads as "where is"
WHERE_Q = re.compile(r"^where is (?P<x>.+?)\??$")
HOLDING_Q = re.compile(r"^what are you holding|^are you holding")
CANNOT_TELL = (
    "I can't tell that from what I see. I can say what's on the table, where something is, "
    "what colour something is, whether I can pick something up, and what I'm holding."
)


@dataclass
class Answer:
    text: str
    by_model: bool  # False: read off the observation
    question: str = ""  # what the model was asked
    clarify: str = ""  # a phrase fitted several objects: ask this instead


def nearest_region(obs: Observation, xy: list[float]) -> str:
    return min(obs.regions, key=lambda r: W.distance_xy(obs.regions[r], xy)).replace("_", " ")


def scene_text(obs: Observation) -> str:
    items = []
    for o in sorted(obs.objects, key=lambda o: o.id):
        where = (
            "in my gripper"
            if o.in_gripper
            else f"on {describe(W.by_id(obs, o.resting_on))}"
            if o.resting_on
            else f"near the {nearest_region(obs, o.position)}"
        )
        items.append(f"- {describe(o)}, {where}")
    return "I see (from the simulator's observation):\n" + "\n".join(items)


QUESTION_PATTERNS = (  # the question kinds the rules read, in the order they are tried
    (SEE_Q, "see"),
    (HOLDING_Q, "holding"),
    (COLOUR_Q, "color"),
    (PICKABLE_Q, "pickable"),
    (WHERE_Q, "where"),
)
MODEL_FAMILIES = {  # question kinds the model was trained on, and how its family asks them
    "color": "What colour is {e}?",
    "pickable": "Is it possible to pick {e} here?",
}


def read_question(text: str) -> tuple[str, str] | None:
    """The rules' reading of a question: its kind and the phrase it is about ("" when it
    names nothing), or None for a question none of the patterns reads."""
    low = WH_IS_RE.sub(r"\1 is", text.strip().lower().replace("\u2019", "'"))
    for pattern, kind in QUESTION_PATTERNS:
        if m := pattern.match(low):
            return kind, m.groupdict().get("x") or ""
    return None


def _holding(obs: Observation) -> Answer:
    held = W.held(obs)
    return Answer(
        f"I'm holding {describe(W.by_id(obs, held))}." if held else "I'm not holding anything.",
        False,
    )


def _where(obs: Observation, o: ObjectState) -> Answer:
    x, y, _ = o.position
    return Answer(
        _sentence(
            f"{describe(o)} is near the {nearest_region(obs, o.position)} (x {x:+.2f} m, "
            f"y {y:+.2f} m), from the simulator's observation."
        ),
        False,
    )


def answer(text: str, obs: Observation, model: Callable[[str, Observation], str]) -> Answer:
    read = read_question(text)
    if read is None:
        return Answer(CANNOT_TELL, False)
    kind, phrase = read
    if kind == "see":
        return Answer(scene_text(obs), False)
    if kind == "holding":
        return _holding(obs)
    g = ground(phrase, obs)
    if g.ambiguous:
        options = " or ".join(describe(o) for o in g.matches)
        return Answer("", False, clarify=f"Which one do you mean: {options}?")
    if g.unique is None:
        return Answer(f"I can't see {phrase} on the table.", False)
    if kind == "where":
        return _where(obs, g.unique)
    return _ask_model(kind, g.unique, obs, model)


def _observed(kind: str, o: ObjectState, obs: Observation) -> str | None:
    """What the observation itself says to a model-family question, where it says it: the
    object's colour; whether it can be picked now (the grasp is free and nothing is on it,
    what the affordance family was trained against)."""
    if kind == "color":
        return o.color or None
    if kind == "pickable":
        return "yes" if pickable(obs, o.id) else "no"
    return None


def _why_not_pickable(o: ObjectState, obs: Observation) -> str:
    held = W.held(obs)
    if held is not None:
        return f"I'm holding {describe(W.by_id(obs, held))}"
    return f"{listed(W.on_top_of(obs, o.id))} is on it"


def _ask_model(
    kind: str, o: ObjectState, obs: Observation, model: Callable[[str, Observation], str]
) -> Answer:
    """The model's answer in its own family; an answer the observation contradicts is not
    passed on as fact: the observation's is, and the reply names what the model said."""
    question = MODEL_FAMILIES[kind].format(e=o.entity)
    said = model(question, obs)
    seen = _observed(kind, o, obs)
    if seen is None or said.strip(" .!").lower() == seen:
        return Answer(said, True, question)
    if kind == "color":
        fact = f"{describe(o)} is {o.color}"
    elif seen == "yes":
        fact = f"yes: nothing is on {describe(o)} and my gripper is free"
    else:
        fact = f"no: {_why_not_pickable(o, obs)}"
    return Answer(
        _sentence(f"{fact}, from the simulator's observation (the model answered "
                  f"\"{said.strip()}\", which the observation contradicts)."),
        False,
        question,
    )  # fmt: skip


# --- a structured question (bus.request_messages.Question), as the understanding step writes it


def answer_question(
    q: Question, obs: Observation, model: Callable[[str, Observation], str], last: int | None
) -> Answer:
    """Every answer is backed by the observation or by the model's own trained family;
    a question neither can back is answered CANNOT_TELL."""
    if q.kind == "see":
        return Answer(scene_text(obs), False)
    if q.kind == "holding":
        return _holding(obs)
    if q.kind == "other" or (q.object is None and q.kind not in ("count", "nearest")):
        return Answer(CANNOT_TELL, False)
    if q.kind == "nearest":
        return _nearest(q, obs, last)
    ref = q.object or ObjectRef(said="anything")
    found = resolve(ref, obs, last)
    if found.unresolved:
        return Answer(found.unresolved, False)
    said = ref.said or "that"
    if q.kind == "count":
        n = len(found.matches)
        return Answer(f"I see {n} that fit{'s' if n == 1 else ''} \"{said}\"" +
                      (f": {listed(found.matches)}." if n else "."), False)  # fmt: skip
    if q.kind == "exists":
        if not found.matches:
            return Answer(f"No, I don't see {said} on the table.", False)
        return Answer(f"Yes: {listed(found.matches)}.", False)
    if not found.matches:
        return Answer(f"I can't see {said} on the table.", False)
    if found.ambiguous:
        return Answer("", False, clarify=f"Which one do you mean: {listed(found.matches)}?")
    o = found.matches[0]
    if q.kind in ("which", "nearest"):
        return Answer(_sentence(f"{describe(o)}."), False)
    if q.kind == "where":
        return _where(obs, o)
    if q.kind == "on":
        above = W.on_top_of(obs, o.id)
        return Answer(f"On {describe(o)}: {listed(above)}." if above
                      else f"Nothing is on {describe(o)}.", False)  # fmt: skip
    if q.kind == "under":
        if o.resting_on is None:
            return Answer(_sentence(f"{describe(o)} is on the table itself."), False)
        below = W.by_id(obs, o.resting_on)
        return Answer(_sentence(f"{describe(o)} is on {describe(below)}."), False)
    return _ask_model(q.kind, o, obs, model)


def _nearest(q: Question, obs: Observation, last: int | None) -> Answer:
    """ "What is nearest to me" / "what is furthest from the bowl": of the objects on the
    table, the one nearest to (or farthest from) the person, or the named object, read off
    the observation; the named object itself is never its own answer."""
    way = "farthest from" if q.farthest else "nearest to"
    pick = max if q.farthest else min
    if q.object is None:
        person = obs.regions[PERSON_REGION]
        if not obs.objects:
            return Answer("I don't see anything on the table.", False)
        o = pick(obs.objects, key=lambda o: W.distance_xy(o.position, person))
        return Answer(_sentence(f"{describe(o)} is the one {way} you."), False)
    found = resolve(q.object, obs, last)
    if found.unresolved:
        return Answer(found.unresolved, False)
    said = q.object.said or "that"
    if not found.matches:
        return Answer(f"I can't see {said} on the table.", False)
    if found.ambiguous:
        return Answer("", False, clarify=f"Which one do you mean: {listed(found.matches)}?")
    anchor = found.matches[0]
    others = [o for o in obs.objects if o.id != anchor.id]
    if not others:
        return Answer(_sentence(f"{describe(anchor)} is the only thing on the table."), False)
    o = pick(others, key=lambda o: W.distance_xy(o.position, anchor.position))
    return Answer(_sentence(f"{describe(o)} is the one {way} {describe(anchor)}."), False)


def _sentence(text: str) -> str:
    """``text`` with its first letter upper case (a description starts "the ...")."""
    return text[:1].upper() + text[1:]


def answer_request(
    request: Request, obs: Observation, model: Callable[[str, Observation], str], last: int | None
) -> Answer:
    """The assistant's answer to a message read as a question: the understanding model's
    structured question, or, for the rules' reading (the fallback), their own patterns
    over the message without a greeting that led into it."""
    if request.by == "model" and request.question is not None:
        return answer_question(request.question, obs, model, last)
    return answer(rules_understand(request.text).text, obs, model)
