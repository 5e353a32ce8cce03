"""Scene questions on a real sim observation with the real model: the model answers only the
families it was trained on; everything else is read off the observation or answered "I can't
tell", never with a bare yes, no or colour the system cannot back."""

from __future__ import annotations

import itertools

import pytest

from agents.questions import CANNOT_TELL, answer, answer_request
from bus.sim_messages import ResetRequest, Scene, SceneObject
from sim_host.env import TabletopEnv
from tasks import world_view as W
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
    assert answer("where's the green bar?", obs, model).text.startswith("The big green bar")
    assert answer("what colour is the purple ball?", obs, model).text.startswith("I can't see")


def test_the_assistants_reading_gives_no_bare_answer_outside_the_models_families(
    obs, model, reader
):
    """The same questions as the assistant handles them: read once by the understanding
    model (the rules where it is unsure), then answered. Only colour and pickability go to
    the model; none of these is either, so no answer may come from it or be bare."""
    questions = _questions()
    assert len(questions) >= 50
    bare, not_questions = [], []
    for q in questions:
        request = reader.read(q)
        if request.intent != "question":
            not_questions.append((q, request.intent))
            continue
        result = answer_request(request, obs, model, None)
        if result.by_model or result.text.strip(" .!").lower() in BARE:
            bare.append((q, result.text))
    assert bare == []
    assert not_questions == []


@pytest.mark.parametrize(
    ("question", "starts"),
    [
        ("how many blocks are on the table?", 'I see 3 that fit "blocks'),
        ("is there a red block?", "Yes: the big red cube"),
        ("is there a purple ball?", "No, I don't see"),
        ("which block is closest to me?", "The big green bar"),
        ("what is on the red cube?", "Nothing is on the big red cube"),
        ("what is under the red cube?", "The big red cube (<obj_1>) is on the table itself."),
        ("where is the green bar?", "The big green bar (<obj_3>) is near the"),
        ("what are you holding?", "I'm not holding anything."),
        ("what's on the table?", "I see (from the simulator"),
    ],
)
def test_the_assistants_reading_answers_from_the_observation(obs, model, reader, question, starts):
    result = answer_request(reader.read(question), obs, model, None)
    assert result.text.startswith(starts) and not result.by_model, result.text


@pytest.mark.parametrize(
    ("question", "way", "anchor"),
    [
        ("which thing is furthest from me?", "far", None),
        ("what is farthest from me", "far", None),
        ("what's closest to me?", "near", None),
        ("what is nearest to the red cube?", "near", "red"),
        ("what is furthest from the red cube?", "far", "red"),
        ("which thing is closest to the blue cylinder?", "near", "blue"),
    ],
)
def test_distance_questions_go_the_way_asked_and_never_name_their_anchor(
    obs, model, reader, question, way, anchor
):
    """The question kind says "distance"; which way comes from the words, and what it is
    measured from is the person (at -y) or the named object, which is not its own answer."""
    pick = max if way == "far" else min
    if anchor is None:
        person = obs.regions["bottom"]
        want = pick(obs.objects, key=lambda o: W.distance_xy(o.position, person))
    else:
        a = next(o for o in obs.objects if o.color == anchor)
        others = [o for o in obs.objects if o.id != a.id]
        want = pick(others, key=lambda o: W.distance_xy(o.position, a.position))
    result = answer_request(reader.read(question), obs, model, None)
    assert not result.by_model
    assert result.text.startswith("The ") and f"({want.entity})" in result.text.split(" is ")[0]
    if anchor is not None:
        assert a.entity not in result.text.split(" is ")[0], result.text


def test_a_colour_the_observation_contradicts_is_not_passed_on_as_fact(obs):
    """The model answering its colour family wrongly ("Green" for a red bar, seen in the
    running graph with a cylinder stacked on the bar): the reply is the observation's."""
    cylinder = next(o for o in obs.objects if o.shape == "cylinder")
    wrong = next(c for c in BLOCK_COLORS if c != cylinder.color)
    colour = answer("what colour is the cylinder?", obs, lambda question, seen: wrong.title())
    assert not colour.by_model and colour.question == f"What colour is {cylinder.entity}?"
    assert f"is {cylinder.color}, from the simulator's observation" in colour.text
    assert f'the model answered "{wrong.title()}"' in colour.text
    agreed = answer("what colour is the cylinder?", obs, lambda q, seen: cylinder.color.title())
    assert agreed.by_model and agreed.text == cylinder.color.title()
