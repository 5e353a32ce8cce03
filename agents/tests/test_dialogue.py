"""Reading, grounding and personalisation on observations from the real simulator (no
services: these are the assistant's pure parts). Requests are read by the shipped
understanding model (the reader the assistant uses); the rules' own tests are the fallback's."""

from __future__ import annotations

import time

import pytest

from agents.compose import Cannot, Clarify, Composition, Context, Placed, compose, undo
from agents.grounding import ground
from agents.intents import classify, understand
from agents.preferences import Profile, cite
from agents.requests import parse
from bus.preference_values import (
    Constraint,
    Favourite,
    MaxHeight,
    NoTouch,
    Placement,
    PreferenceValue,
    Subject,
    Target,
)
from bus.profile_messages import Preference
from bus.request_messages import Action, ObjectRef, Request
from bus.request_messages import Target as RequestTarget
from bus.sim_messages import ResetRequest, Scene, SceneObject
from sim_host.env import TabletopEnv
from tasks import thresholds as T
from tasks import world_view as W
from tasks.goals import GraspGoal, PlaceGoal, PointGoal, RelativeGoal, StackGoal, TowerGoal
from tasks.prompts import point_text
from tasks.relations import target_point


@pytest.fixture(scope="module")
def env():
    e = TabletopEnv("agents-test")
    yield e
    e.close()


def block(color: str, x: float, y: float, shape: str = "cube") -> SceneObject:
    return SceneObject(kind="block", color=color, shape=shape, size="large", position=[x, y])


def observe(env, *objects: SceneObject):
    return env.reset_request(ResetRequest(scene=Scene(objects=list(objects))))


def pref(
    pid: int, kind: str, value: PreferenceValue, words: str, source: str = "stated"
) -> Preference:
    now = time.time()
    return Preference(
        id=pid,
        kind=kind,
        key=f"{kind}:{pid}",
        value=value,
        words=words,
        source=source,
        confidence=1.0,
        valid_from=now,
        said_at=now,
    )


def no_inference(_scenario):
    raise AssertionError("inference was not expected here")


@pytest.mark.parametrize(
    ("text", "intent"),
    [
        ("I like red things in the top left corner", "maybe_preference"),
        ("put the red block where I like it", "instruction"),
        ("Can you put the red block on the blue one?", "instruction"),
        ("no, reds go bottom right", "correction"),
        ("What do you know about me?", "profile"),
        ("forget me", "forget"),
        ("why did you do that?", "why"),
        ("What colour is the cube?", "question"),
        ("yes", "confirm"),
        ("stop", "cancel"),
        ("always put fruit in the blue bin", "maybe_preference"),
        ("help", "help"),
        ("   ", "empty"),
        ("hey, what colour is the bar on the left?", "question"),
        ("Hey, put the red block on the blue one", "instruction"),
        ("hello, why did you do that?", "why"),
        ("hey there", "greeting"),
        ("Good morning!", "greeting"),
    ],
)
def test_intents(text, intent):
    assert classify(text) == intent


def test_a_greeting_that_leads_into_a_question_is_read_as_the_question():
    read = understand("hey, what colour is the bar on the left?")
    assert read.text == "what colour is the bar on the left?" and read.request is None
    assert understand("Hey, tidy up").request.action == "tidy"


def test_instructions_parse_into_requests_with_clauses():
    r = parse("Please stack <obj_1> on <obj_2> without touching the black block.")
    assert (r.action, r.subject, r.target) == ("stack", "<obj_1>", "<obj_2>")
    assert [(c.kind, c.object) for c in r.clauses] == [("no_touch", "the black block")]
    assert parse("move the green cube to the top left corner").region == "top_left"
    assert parse("put the red block where I like it").action == "place_preferred"
    assert parse("tidy up").action == "tidy"
    assert parse("the weather is nice") is None
    # a place relative to an object is not a region: not understood rather than done wrong
    assert parse("put the blue triangle to the left of the red cylinder") is None
    assert parse("put the red cube next to the blue one") is None
    assert parse("lift the black cylinder and set it down on the red bar") is None
    assert (
        parse("put the red block on the blue one and then move the green one to the top right")
        is None
    )
    assert parse("stack <obj_1> on <obj_2> and never stack more than two high").clauses


def test_grounding_finds_one_asks_between_several_and_reads_left(env):
    obs = observe(
        env,
        block("red", -0.15, 0.0),
        block("red", 0.15, 0.0, "cylinder"),
        block("blue", 0.0, -0.12),
    )
    assert ground("the blue one", obs).unique.color == "blue"
    assert ground("the red block", obs).ambiguous
    assert ground("the red cylinder", obs).unique.shape == "cylinder"
    both = list(ground("the red block", obs).matches)
    assert ground("the left one", obs, among=both).unique.position[0] < 0
    assert ground("the purple block", obs).matches == ()
    assert ground("<obj_3>", obs).unique.id == 3


def test_a_placement_rule_and_a_constraint_become_the_instruction(env, reader):
    obs = observe(
        env, block("red", 0.12, -0.05), block("blue", -0.1, -0.08), block("black", 0.02, 0.1)
    )
    rule = pref(
        1,
        "placement",
        Placement(subject=Subject(color="red"), target=Target(region="top_left")),
        "I like red things in the top left corner",
    )
    result = compose(
        reader.read("put the red block where I like it"), obs, Profile([rule]), no_inference
    )
    assert isinstance(result, Composition)
    (task,) = result.subtasks
    assert task.instruction == "Put <obj_1> in the top left corner."
    assert task.goal == PlaceGoal(1, "top_left") and task.because == [rule]
    assert cite(rule).endswith('you said: "I like red things in the top left corner"')
    careful = pref(
        2,
        "constraint",
        Constraint(rule=NoTouch(object="black block")),
        "never touch the black block",
    )
    stacked = compose(
        reader.read("put the red block on the blue one"), obs, Profile([careful]), no_inference
    )
    assert (
        stacked.subtasks[0].instruction
        == "Stack <obj_1> on <obj_2> without touching the black block."
    )
    assert stacked.subtasks[0].goal == StackGoal(1, 2) and stacked.used == [careful]


def test_missing_knowledge_and_ambiguity_are_said_not_guessed(env, reader):
    obs = observe(env, block("red", -0.15, 0.0), block("red", 0.15, 0.0), block("blue", 0.0, -0.12))
    assert isinstance(
        compose(reader.read("put the red block on the blue one"), obs, Profile(), no_inference),
        Clarify,
    )
    nothing = compose(
        reader.read("put the blue block where I like it"), obs, Profile(), no_inference
    )
    assert isinstance(nothing, Cannot) and "haven't told me" in nothing.reason
    fav = compose(reader.read("pick up my favourite block"), obs, Profile(), no_inference)
    assert isinstance(fav, Cannot) and "favourite" in fav.reason
    green = pref(3, "favourite", Favourite(attribute="color", value="blue"), "blue is my favourite")
    picked = compose(reader.read("pick up my favourite block"), obs, Profile([green]), no_inference)
    assert picked.subtasks[0].instruction == "Grasp <obj_3>." and picked.used == [green]


def test_sorting_is_one_corner_per_colour_the_rest_stacked_and_keeps_a_liked_corner(env, reader):
    obs = observe(
        env,
        block("red", -0.15, 0.05),
        block("blue", 0.15, 0.05),
        block("red", 0.05, -0.1),
        block("blue", -0.05, -0.1),
    )
    reds = pref(
        1,
        "placement",
        Placement(subject=Subject(color="red"), target=Target(region="top_right")),
        "red things go in the top right corner",
    )
    result = compose(
        reader.read("sort the blocks by colour into corners"), obs, Profile([reds]), no_inference
    )
    assert isinstance(result, Composition)
    goals = [t.goal for t in result.subtasks]
    red_corner = [g for g in goals if g.family == PlaceGoal.family and g.target in (1, 3)]
    assert [g.region for g in red_corner] == ["top_right"]  # the person's corner for reds
    (blue_place,) = [g for g in goals if g.family == PlaceGoal.family and g.target in (2, 4)]
    assert blue_place.region != "top_right"
    # a corner holds one block: the other block of each colour is stacked on the first
    red_base, blue_base = red_corner[0].target, blue_place.target
    stacks = {(g.top, g.bottom) for g in goals if g.family == StackGoal.family}
    assert stacks == {(4 - red_base, red_base), (6 - blue_base, blue_base)}
    assert result.used == [reds]
    done = observe(env, block("red", -0.32, -0.22), block("blue", 0.32, 0.22))
    already = compose(
        reader.read("sort the blocks by colour into corners"), done, Profile(), no_inference
    )
    assert isinstance(already, Cannot) and "already sorted" in already.reason


# --- issue 13's abilities, composed from the understanding model's reading -----------------


def test_several_actions_run_in_order_and_it_is_the_object_moved_before(env, reader):
    obs = observe(
        env, block("red", 0.12, -0.05), block("blue", -0.1, -0.08), block("green", 0.02, 0.1, "bar")
    )
    text = (
        "grab the red block and plonk it on the blue one, then move the green bar to the top right"
    )
    result = compose(reader.read(text), obs, Profile(), no_inference)
    assert isinstance(result, Composition), result
    # the pick is part of the stack (holding the block, the model would only pick it again),
    # and the stack goes last: the two share no object, and the model plans badly once a
    # stack stands on the table
    assert [t.goal for t in result.subtasks] == [PlaceGoal(3, "top_right"), StackGoal(1, 2)]
    assert any("stacking last" in n for n in result.notes)
    said_order = compose(
        reader.read(
            "put the green bar on the blue one and then put the red block on the green bar"
        ),
        obs,
        Profile(),
        no_inference,
    )
    assert [t.goal for t in said_order.subtasks] == [StackGoal(3, 2), TowerGoal((2, 3, 1))]
    anchored = compose(  # the place is relative to the bar the stack moves: said order kept
        reader.read("put the green bar on the red block, then put the blue one left of the bar"),
        obs, Profile(), no_inference,
    )  # fmt: skip
    assert [t.goal for t in anchored.subtasks] == [StackGoal(3, 1), RelativeGoal(2, "left_of", 3)]
    assert not any("stacking last" in n for n in anchored.notes)
    assert result.subject == 3 and result.placed == Placed("place", region="top_right")


def test_a_tower_of_everything_and_a_max_height_rule_that_forbids_it(env, reader):
    obs = observe(
        env, block("red", 0.12, -0.05), block("blue", -0.1, -0.08), block("green", 0.02, 0.1)
    )
    result = compose(
        reader.read("stack all the blocks into one tower"), obs, Profile(), no_inference
    )
    assert isinstance(result, Composition), result
    first, second = [t.goal for t in result.subtasks]
    # one tower, not two stacks: the second block's goal holds only on the first standing
    assert isinstance(first, StackGoal) and second == TowerGoal(
        (first.bottom, first.top, second.top)
    )
    assert set(second.ids) == {1, 2, 3}
    low = pref(
        4, "constraint", Constraint(rule=MaxHeight(levels=2)), "never stack more than two high"
    )
    refused = compose(reader.read("stack all the blocks into one tower"), obs, Profile([low]),
                      no_inference)  # fmt: skip
    assert isinstance(refused, Cannot) and "3 high" in refused.reason


def test_a_follow_up_takes_the_last_jobs_verb_and_place_and_goes_on_top(env, reader):
    obs = observe(
        env, block("red", 0.12, -0.05), block("blue", -0.1, -0.08), block("green", 0.02, 0.1)
    )
    before = Context(last=1, placed=Placed("stack", object=2))
    follow = reader.read("do the same with the green one", previous_verb="stack")
    result = compose(follow, obs, Profile(), no_inference, before)
    assert isinstance(result, Composition), result
    assert [t.goal for t in result.subtasks] == [StackGoal(3, 2)]
    other = compose(reader.read("put the other one on it"), obs, Profile(), no_inference,
                    Context(last=2))  # fmt: skip
    assert isinstance(other, Clarify)  # red and green are both "other" than the blue block


def test_ordinals_and_relations_pick_the_object(env, reader):
    obs = observe(
        env,
        block("red", -0.2, 0.0),
        block("red", 0.0, 0.0),
        block("red", 0.2, 0.0),
        block("blue", 0.0, 0.15, "cylinder"),
    )
    second = compose(reader.read("put the second red block from the left on the blue cylinder"),
                     obs, Profile(), no_inference)  # fmt: skip
    assert [t.goal for t in second.subtasks] == [StackGoal(2, 4)]
    rightmost = compose(reader.read("pick up the rightmost red block"), obs, Profile(),
                        no_inference)  # fmt: skip
    assert [t.goal for t in rightmost.subtasks] == [GraspGoal(3)]


def test_a_place_relative_to_an_object_is_a_point_judged_by_the_relation(env, reader):
    """ "next to the blue one": the model is asked for l2's `place … at [x, y]` at a free
    point beside it, and the job is judged by the relation itself, not by the point."""
    obs = observe(env, block("red", 0.12, -0.05), block("blue", -0.1, -0.08),
                  block("green", 0.2, 0.15))  # fmt: skip
    result = compose(reader.read("put the red cube left of the blue one"), obs, Profile(),
                     no_inference)  # fmt: skip
    (task,) = result.subtasks
    assert task.goal == RelativeGoal(1, "left_of", 2)
    point = target_point("left_of", W.by_id(obs, 1), W.by_id(obs, 2), obs)
    assert task.instruction == f"Put <obj_1> at {point_text(point)}."
    between = compose(reader.read("put the red cube between the blue one and the green one"),
                      obs, Profile(), no_inference)  # fmt: skip
    assert [t.goal for t in between.subtasks] == [RelativeGoal(1, "between", 2, 3)]
    itself = compose(reader.read("put the red cube next to the red cube"), obs, Profile(),
                     no_inference)  # fmt: skip
    assert isinstance(itself, Cannot) and "itself" in itself.reason


def test_undo_puts_back_on_the_spot_or_at_the_point_it_was(env):
    x, y = -0.32, 0.22  # the top left corner's point
    before = observe(env, block("red", x, y), block("blue", 0.1, -0.1), block("green", 0.15, 0.1))
    after = observe(env, block("red", 0.0, 0.0), block("blue", 0.1, -0.1), block("green", 0.2, 0.1))
    result = undo(before, after)
    assert isinstance(result, Composition) and result.notes == []
    green = W.by_id(before, 3).position
    point = (round(green[0], 2), round(green[1], 2))
    assert [t.goal for t in result.subtasks] == [PlaceGoal(1, "top_left"), PointGoal(3, point)]
    assert result.subtasks[1].instruction == f"Put <obj_3> at {point_text(point)}."
    assert isinstance(undo(after, after), Cannot)


def test_give_puts_the_object_at_the_persons_edge_of_the_table(env, reader):
    obs = observe(env, block("red", 0.12, 0.1), block("blue", -0.1, -0.08))
    result = compose(reader.read("hand me the red block"), obs, Profile(), no_inference)
    assert [t.goal for t in result.subtasks] == [PlaceGoal(1, "bottom")]  # the person is at -y
    assert result.subtasks[0].instruction == "Put <obj_1> in the bottom edge of the table."


def test_stacking_a_block_on_the_one_standing_on_it_is_a_plain_stack(env, reader):
    """Blue stands on red; "put the red cube on the blue cube" cannot keep blue on red (the
    probe's goal asked for both and reported a stack that held on the table as not done)."""
    red = block("red", 0.1, 0.0)
    blue = SceneObject(kind="block", color="blue", shape="cube", size="large", on=0)
    obs = observe(env, red, blue)
    assert W.by_id(obs, 2).resting_on == 1
    result = compose(reader.read("put the red cube on the blue cube"), obs, Profile(), no_inference)
    assert isinstance(result, Composition), result
    assert [t.goal for t in result.subtasks] == [StackGoal(1, 2)]


def test_a_little_moves_part_of_the_way_towards_a_region_or_an_object(env, reader):
    """ "nudge it a bit towards the middle": a point LITTLE_MOVE along the way, planned as
    l2's `place … at [x, y]` and judged at that point, not the whole way."""
    obs = observe(env, block("red", 0.2, 0.1), block("blue", -0.15, -0.1),
                  block("green", 0.25, -0.12))  # fmt: skip
    result = compose(reader.read("nudge the red cube a bit towards the middle"), obs, Profile(),
                     no_inference)  # fmt: skip
    assert isinstance(result, Composition), result
    (task,) = result.subtasks
    red = W.by_id(obs, 1)
    assert isinstance(task.goal, PointGoal) and task.goal.target == 1
    moved = W.distance_xy(red.position, task.goal.point)
    assert moved == pytest.approx(T.LITTLE_MOVE)
    before, after = (
        W.distance_xy(p, obs.regions["center"]) for p in (red.position, task.goal.point)
    )
    assert after == pytest.approx(before - T.LITTLE_MOVE)
    assert task.instruction == f"Put <obj_1> at {point_text(task.goal.point)}."
    toward = compose(reader.read("move the red cube slightly closer to the blue one"), obs,
                     Profile(), no_inference)  # fmt: skip
    assert isinstance(toward, Composition), toward
    (task,) = toward.subtasks
    closer = W.distance_xy(task.goal.point, W.by_id(obs, 2).position)
    assert closer < W.distance_xy(red.position, W.by_id(obs, 2).position) - T.POINT_TOLERANCE


def test_a_little_with_no_way_said_or_no_way_left_is_said_not_guessed(env):
    obs = observe(env, block("red", 0.0, 0.0), block("blue", 0.2, 0.0))
    red = ObjectRef(color="red", said="the red cube")

    def nudge(target: RequestTarget | None) -> Cannot:
        action = Action(verb="push", subject=red, target=target, a_little=True)
        request = Request(text="…", intent="instruction", actions=[action])
        result = compose(request, obs, Profile(), no_inference)
        assert isinstance(result, Cannot), result
        return result

    assert "Which way" in nudge(None).reason
    assert "already there" in nudge(RequestTarget(region="center")).reason
    many = Request(text="…", intent="instruction", actions=[Action(
        verb="push", subject=ObjectRef(every=True, said="everything"),
        target=RequestTarget(region="left"), a_little=True)])  # fmt: skip
    assert "one thing" in compose(many, obs, Profile(), no_inference).reason
