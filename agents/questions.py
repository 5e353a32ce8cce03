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

from agents.grounding import describe, ground
from bus.sim_messages import Observation
from tasks import world_view as W

COLOUR_Q = re.compile(r"^what colou?r is (?P<x>.+?)\??$")
PICKABLE_Q = re.compile(
    r"^(can you|could you|is it possible to) (pick|grasp|grab)( up)? (?P<x>.+?)( up)?"
    r"( here| now| right now)?\??$"
)
SEE_Q = re.compile(
    r"^what (do you see|is on the table|'s on the table|objects are there|is there)"
    r"|^describe the (scene|table)"
)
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


def answer(text: str, obs: Observation, model: Callable[[str, Observation], str]) -> Answer:
    low = text.strip().lower()
    if SEE_Q.match(low):
        return Answer(scene_text(obs), False)
    if HOLDING_Q.match(low):
        held = W.held(obs)
        return Answer(
            f"I'm holding {describe(W.by_id(obs, held))}." if held else "I'm not holding anything.",
            False,
        )
    for pattern, template in (
        (COLOUR_Q, "What colour is {e}?"),
        (PICKABLE_Q, "Is it possible to pick {e} here?"),
        (WHERE_Q, ""),
    ):
        m = pattern.match(low)
        if not m:
            continue
        g = ground(m["x"], obs)
        if g.ambiguous:
            options = " or ".join(describe(o) for o in g.matches)
            return Answer("", False, clarify=f"Which one do you mean: {options}?")
        if g.unique is None:
            return Answer(f"I can't see {m['x']} on the table.", False)
        o = g.unique
        if not template:
            where = nearest_region(obs, o.position)
            x, y, _ = o.position
            return Answer(
                f"{describe(o)} is near the {where} (x {x:+.2f} m, y {y:+.2f} m), "
                "from the simulator's observation.",
                False,
            )
        question = template.format(e=o.entity)
        return Answer(model(question, obs), True, question)
    return Answer(CANNOT_TELL, False)
