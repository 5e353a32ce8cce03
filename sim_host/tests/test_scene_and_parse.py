"""Seeded scenes, explicit-scene validation and the skill parser; errors name the problem."""

from __future__ import annotations

import pytest

from bus.sim_messages import Observation, SceneObject
from sim_host.constants import MAX_OBJECTS
from sim_host.parse import parse_skill
from sim_host.scene import sample_scene
from sim_host.tests.conftest import block, scene


def test_seeded_scene_has_no_overlaps_and_is_on_the_table(env) -> None:
    obs = env.reset(seed=3, n_objects=8)
    assert isinstance(obs, Observation) and len(obs.objects) == 8
    assert [o.entity for o in obs.objects] == [f"<obj_{i}>" for i in range(1, 9)]
    for o in obs.objects:
        assert o.resting_on is None and not o.in_gripper and o.kind == "block"
        assert abs(o.position[0]) < 0.4 and abs(o.position[1]) < 0.3
    assert sample_scene(3, 8)[2].spec.name == sample_scene(3, 8)[2].spec.name


def test_scene_with_household_objects_and_receptacles(env) -> None:
    obs = env.reset(seed=1, n_objects=6, n_household=3, n_receptacles=1)
    kinds = [o.kind for o in obs.objects]
    assert (
        kinds.count("receptacle") == 1 and kinds.count("object") == 3 and kinds.count("block") == 3
    )
    assert all(o.category for o in obs.objects)


@pytest.mark.parametrize(
    ("objects", "message"),
    [
        ([block("red", 0.0, 0.0), block("blue", 0.01, 0.0)], "overlaps"),
        ([block("red", 0.39, 0.0)], "off the table"),
        ([block("pink", 0.0, 0.0)], "unknown block colour 'pink'"),
        ([block("red", 0.0, 0.0, shape="star")], "unknown block shape 'star'"),
        ([SceneObject(kind="object", name="unicorn")], "unknown household object 'unicorn'"),
        ([SceneObject(kind="robot")], "unknown kind 'robot'"),
        ([block("red", 0.0, 0.0, on=0)], "'on' must name another"),
        ([block("red", 0.0, 0.0, on=5)], "'on' must name another"),
    ],
)
def test_explicit_scene_validation(env, objects, message) -> None:
    with pytest.raises(ValueError, match=message):
        env.reset(scene=scene(*objects))


def test_too_many_objects(env) -> None:
    with pytest.raises(ValueError, match=f"at most {MAX_OBJECTS}"):
        env.reset(scene=scene(*[SceneObject() for _ in range(MAX_OBJECTS + 1)]))
    with pytest.raises(ValueError, match=f"at most {MAX_OBJECTS}"):
        env.reset(seed=0, n_objects=MAX_OBJECTS + 1)


def test_parser_accepts_the_skill_forms() -> None:
    assert parse_skill("pick <obj_2>").obj == 2
    assert parse_skill("place <obj_2> on <obj_4>").target == 4
    assert parse_skill("place <obj_2> in <obj_5>").relation == "in"
    assert parse_skill("place <obj_2> at top_left").region == "top_left"
    assert parse_skill("place <obj_2> at [0.1, -0.2]").point == (0.1, -0.2)
    assert parse_skill("place <obj_2> on the table").table
    assert parse_skill("push <obj_1> to <obj_3>").target == 3
    assert parse_skill("push <obj_1> to top_left corner").region == "top_left"
    assert parse_skill("Push <obj_1> to the bottom right corner.").region == "bottom_right"
    assert parse_skill("grasp <obj_3>").verb == "pick"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty skill"),
        ("grab <obj_2>", "unknown skill 'grab'"),
        ("pick obj_2", "expected an object like <obj_2>, got 'obj_2'"),
        ("pick <obj_9>", "unknown object <obj_9>"),
        ("place <obj_2> under <obj_3>", "got 'under'"),
        ("place <obj_2> at top_middle", "unknown region 'top_middle'"),
        ("push <obj_1> to", "needs a target"),
        ("pick <obj_1> now", "unexpected 'now'"),
    ],
)
def test_parser_errors_name_the_bad_part(text, message) -> None:
    with pytest.raises(ValueError, match=message):
        parse_skill(text, n_objects=5)


def test_do_raises_on_malformed_skill(env) -> None:
    env.reset(seed=0, n_objects=3)
    with pytest.raises(ValueError, match="unknown object <obj_4>"):
        env.do("pick <obj_4>")
