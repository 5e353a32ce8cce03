"""Structured object references and scene questions on a real MuJoCo scene: relations,
ordinals, superlatives, pronouns, and answers backed by the observation."""

from __future__ import annotations

import pytest

from agents.questions import CANNOT_TELL, answer_question
from agents.references import resolve
from bus.request_messages import ObjectRef, Question, Relation
from bus.sim_messages import ResetRequest, Scene, SceneObject
from sim_host.env import TabletopEnv

RED, BLUE, GREEN, SMALL_RED, BOWL, YELLOW = 1, 2, 3, 4, 5, 6


@pytest.fixture(scope="module")
def obs():
    """red cube left with a small red cube on it, blue cylinder right, green bar in front
    (nearest the person, at -y), a (blue) bowl at the back, a yellow triangle in the middle."""
    env = TabletopEnv("references-test")
    try:
        large = {"kind": "block", "size": "large"}
        objects = [
            SceneObject(**large, color="red", shape="cube", position=[-0.2, 0.0]),
            SceneObject(**large, color="blue", shape="cylinder", position=[0.2, 0.0]),
            SceneObject(**large, color="green", shape="bar", position=[0.0, -0.2]),
            SceneObject(kind="block", color="red", shape="cube", size="small", on=0),  # on red
            SceneObject(kind="object", name="bowl", position=[0.0, 0.2]),
            SceneObject(kind="block", color="yellow", shape="triangle", size="small",
                        position=[0.0, 0.0]),
        ]  # fmt: skip
        yield env.reset_request(ResetRequest(scene=Scene(objects=objects)))
    finally:
        env.close()


def ids(found) -> list[int]:
    return [o.id for o in found.matches]


def test_attributes_every_and_ambiguity(obs):
    assert ids(resolve(ObjectRef(color="red"), obs)) == [RED, SMALL_RED]
    assert ids(resolve(ObjectRef(color="red", size="small"), obs)) == [SMALL_RED]
    assert ids(resolve(ObjectRef(shape="block"), obs)) == [RED, BLUE, GREEN, SMALL_RED, YELLOW]
    assert ids(resolve(ObjectRef(name="bowl"), obs)) == [BOWL]
    assert resolve(ObjectRef(color="purple"), obs).matches == ()


@pytest.mark.parametrize(
    ("kind", "anchor", "expected"),
    [
        ("left_of", ObjectRef(shape="cylinder"), [RED, GREEN, SMALL_RED, BOWL, YELLOW]),
        ("right_of", ObjectRef(shape="bar"), [BLUE]),
        ("behind", ObjectRef(shape="bar"), [RED, BLUE, SMALL_RED, BOWL, YELLOW]),
        ("in_front_of", ObjectRef(name="bowl"), [RED, BLUE, GREEN, SMALL_RED, YELLOW]),
        ("next_to", ObjectRef(color="red", size="large"), [SMALL_RED]),
        ("next_to", ObjectRef(color="yellow"), []),
        ("on", ObjectRef(color="red", size="large"), [SMALL_RED]),
        ("under", ObjectRef(color="red", size="small"), [RED]),
    ],
)
def test_relations(obs, kind, anchor, expected):
    found = resolve(ObjectRef(relation=Relation(kind=kind, anchor=anchor)), obs)
    assert ids(found) == expected


def test_between_ordinal_superlative_and_pronouns(obs):
    between = Relation(kind="between", anchor=ObjectRef(color="red", size="large"),
                       second=ObjectRef(color="blue", shape="block"))  # fmt: skip
    assert ids(resolve(ObjectRef(relation=between), obs)) == [YELLOW]
    front_back = Relation(
        kind="between", anchor=ObjectRef(shape="bar"), second=ObjectRef(name="bowl")
    )
    assert ids(resolve(ObjectRef(relation=front_back), obs)) == [YELLOW]
    second_left = ObjectRef(shape="block", ordinal=2, ordinal_axis="left")
    assert ids(resolve(second_left, obs))[0] in (RED, SMALL_RED, GREEN)
    assert ids(resolve(ObjectRef(shape="block", ordinal=-1, ordinal_axis="left"), obs)) == [BLUE]
    assert ids(resolve(ObjectRef(superlative="closest_to_me"), obs)) == [GREEN]
    assert ids(resolve(ObjectRef(superlative="farthest_from_me"), obs)) == [BOWL]
    assert ids(resolve(ObjectRef(pronoun="it", said="it"), obs, last=BLUE)) == [BLUE]
    assert "refers to" in resolve(ObjectRef(pronoun="it", said="it"), obs).unresolved
    other = ObjectRef(color="red", pronoun="other", said="the other red one")
    assert ids(resolve(other, obs, last=RED)) == [SMALL_RED]
    too_many = resolve(ObjectRef(shape="bar", ordinal=3), obs)
    assert too_many.matches == () and "only see 1" in too_many.unresolved


def test_scene_questions_are_answered_from_the_observation(obs, model):
    def ask(kind, ref=None, last=None):
        return answer_question(Question(kind=kind, object=ref), obs, model, last)

    count = ask("count", ObjectRef(color="red", said="red blocks"))
    assert count.text.startswith('I see 2 that fit "red blocks"') and not count.by_model
    assert ask("exists", ObjectRef(color="purple", said="a purple block")).text.startswith("No,")
    assert ask("exists", ObjectRef(shape="bar", said="a bar")).text.startswith("Yes:")
    assert "green bar" in ask("nearest").text
    assert ask("on", ObjectRef(color="blue", said="the blue one")).clarify  # cylinder or bowl
    assert ask("on", ObjectRef(shape="cylinder", said="the cylinder")).text.startswith("Nothing")
    on_red = ask("on", ObjectRef(color="red", size="large", said="the big red cube")).text
    assert on_red.startswith("On the big red cube") and "the red cube (<obj_4>)" in on_red
    under = ask("under", ObjectRef(color="red", size="small", said="the small red cube")).text
    assert under.endswith("is on the big red cube (<obj_1>).")
    assert ask("where", ObjectRef(name="bowl", said="the bowl")).text.startswith("The bowl")
    assert ask("holding").text == "I'm not holding anything."
    assert ask("other", ObjectRef(color="red")).text == CANNOT_TELL
    assert ask("which", ObjectRef(color="red", said="the red one")).clarify.startswith("Which")
    colour = ask("color", ObjectRef(shape="cylinder", said="the cylinder"))
    assert colour.question == "What colour is <obj_2>?"  # the model is asked in its family;
    # what reaches the person is blue, the model's answer where it agrees, else the scene's
    assert colour.text.lower() == "blue" if colour.by_model else " is blue, " in colour.text


def test_a_pick_the_observation_decides_is_answered_from_it(obs):
    """The affordance family's answer is checked as its training labels were made (the
    grasp free, nothing on the object): a contradicted yes or no is not passed on."""

    def ask(said: ObjectRef, model_says: str):
        question = Question(kind="pickable", object=said)
        return answer_question(question, obs, lambda q, seen: model_says, None)

    big_red = ObjectRef(color="red", size="large", said="the big red cube")
    blocked = ask(big_red, "yes")
    assert not blocked.by_model and blocked.text.startswith("No: the red cube (<obj_4>) is on it")
    assert 'the model answered "yes"' in blocked.text
    bar = ObjectRef(shape="bar", said="the bar")
    assert ask(bar, "no").text.startswith("Yes: nothing is on the big green bar")
    agreed = ask(bar, "yes")
    assert agreed.by_model and agreed.text == "yes"
