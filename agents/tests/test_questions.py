"""Scene questions on a real sim observation with the real model: the model answers only the
families it was trained on; everything else is read off the observation or answered "I can't
tell", never with a bare yes, no or colour the system cannot back."""

from __future__ import annotations

import itertools

import pytest

from agents.questions import CANNOT_TELL, answer
from bus.sim_messages import ResetRequest, Scene, SceneObject
from sim_host.env import TabletopEnv
from tasks.base import BLOCK_COLORS

BARE = {"yes", "no", *BLOCK_COLORS}
OUT_OF_FAMILY = (  # {a}, {b}: object phrases in the scene; none is a family the model knows
    "are there more blocks like {a}?",
    "is there {a} on the table?",
    "which block is closest to me?",
    "what is under {a}?",
    "what's on top of {a}?",
    "is {a} bigger than {b}?",
    "how far is {a} from {b}?",
    "are {a} and {b} the same colour?",
    "which is heavier, {a} or {b}?",
    "did you move {a} before?",
    "how many things are there?",
    "is {a} touching {b}?",
)
PHRASES = ("the red cube", "the blue cylinder", "the green bar", "the red block", "the blue one")


@pytest.fixture(scope="module")
def obs():
    env = TabletopEnv("questions-test")
    try:
        objects = [
            SceneObject(kind="block", color="red", shape="cube", position=[0.12, 0.0]),
            SceneObject(kind="block", color="blue", shape="cylinder", position=[-0.12, 0.05]),
            SceneObject(kind="block", color="green", shape="bar", position=[0.0, -0.15]),
        ]
        yield env.reset_request(ResetRequest(scene=Scene(objects=objects)))
    finally:
        env.close()


def _questions() -> list[str]:
    out = []
    for template in OUT_OF_FAMILY:
        for a, b in itertools.permutations(PHRASES, 2):
            q = template.format(a=a, b=b)
            if q not in out:
                out.append(q)
    return out


def test_no_bare_answer_to_a_question_outside_the_models_families(obs, model):
    questions = _questions()
    assert len(questions) >= 50
    bare = []
    for q in questions:
        result = answer(q, obs, model)
        if result.by_model or result.text.strip(" .!").lower() in BARE:
            bare.append((q, result.text))
    assert bare == []
    assert answer("how many things are there?", obs, model).text == CANNOT_TELL


def test_the_model_answers_its_own_family_and_the_observation_the_rest(obs, model):
    colour = answer("what colour is the cylinder?", obs, model)
    assert colour.by_model and colour.question == "What colour is <obj_2>?"
    assert colour.text.strip(" .").lower() in BLOCK_COLORS
    where = answer("where is the green bar?", obs, model)
    assert not where.by_model and "from the simulator's observation" in where.text
    assert answer("what are you holding?", obs, model).text == "I'm not holding anything."
    assert answer("what's on the table?", obs, model).text.startswith("I see (from the simulator")
    assert answer("where's the green bar?", obs, model).text.startswith("the big green bar")
    assert answer("what colour is the purple ball?", obs, model).text.startswith("I can't see")
