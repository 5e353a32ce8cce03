"""The assistant end to end over real processes: a router, the MuJoCo sim, the model host
with the shipped checkpoint, the profiles service on a SQLite file, and the assistant.
Outcomes are checked on the physics (the sim's own state), not on what the assistant says."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from collections.abc import Iterator

import pytest
import zenoh
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from bench.tests.documented import assert_documented_keys
from bus import keys
from bus.assistant_messages import AssistantEvent, ChatMessage, TurnSummary
from bus.chat import AssistantUnavailable, ChatClient
from bus.liveliness import list_alive
from bus.model_client import ModelClient
from bus.profiles_client import ProfilesClient
from bus.schema import encode
from bus.session import ROUTER_ENV, BusConfig, open_session
from bus.sim_client import SimClient
from bus.sim_messages import Disturbance, Observation, ResetRequest, Scene, SceneObject
from tabletalk.local_graph import free_endpoint
from tasks import thresholds as T
from tasks import world_view as W
from tasks.goals import PlaceGoal, PointGoal, RelativeGoal, SortGoal, StackGoal, TowerGoal
from tests.conftest import Processes, wait_listening, wait_until

READY_S = 90
TURN_S = 180
ROLES = {"router", "sim", "model", "profiles", "assistant"}


def block(color: str, x: float, y: float, shape: str = "cube") -> SceneObject:
    return SceneObject(kind="block", color=color, shape=shape, size="large", position=[x, y])


ONE_RED = Scene(
    objects=[
        block("red", 0.12, -0.05),
        block("blue", -0.1, -0.08),
        block("green", 0.02, 0.1, "cylinder"),
    ]
)
TWO_RED = Scene(
    objects=[block("red", -0.15, 0.0), block("red", 0.15, 0.0), block("blue", 0.0, -0.12)]
)

FOUR = Scene(
    objects=[
        block("red", -0.15, 0.05),
        block("blue", 0.15, 0.05),
        block("red", 0.05, -0.1),
        block("blue", -0.05, -0.1),
    ]
)


class Stack:
    def __init__(self, procs: Processes, endpoint: str) -> None:
        self.procs = procs
        self.endpoint = endpoint
        self.model: object = None
        self.sim: object = None
        self.assistant: object = None

    def start_model(self) -> None:
        self.model = self.procs.tabletalk("model", "--threads", "1", "--id", "e2e")

    def start_assistant(self) -> None:
        self.assistant = self.procs.tabletalk("assistant")

    def start_sim(self) -> None:
        self.sim = self.procs.tabletalk(
            "sim", "--robot", "sim", "--publish-hz", "0", "--camera-hz", "0"
        )


def stack_env(endpoint: str, db) -> dict[str, str]:
    env = {
        **os.environ,
        ROUTER_ENV: endpoint,
        "PYTHONUNBUFFERED": "1",
        "TABLETALK_PROFILES_DB": str(db),
        "MUJOCO_GL": "egl",
        "HF_HUB_OFFLINE": "1",
    }
    env.pop("TABLETALK_PARENT_PID", None)
    return env


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> Iterator[Stack]:
    endpoint = free_endpoint()
    db = tmp_path_factory.mktemp("assistant") / "profiles.db"
    procs = Processes(stack_env(endpoint, db))
    try:
        procs.tabletalk("router", stdout=None, stderr=None)
        wait_listening(int(endpoint.rsplit(":", 1)[1]))
        s = Stack(procs, endpoint)
        s.start_sim()
        s.start_model()
        procs.tabletalk("profiles")
        s.start_assistant()
        with open_session(BusConfig(router=endpoint)) as session:
            wait_until(lambda: {x.role for x in list_alive(session)} >= ROLES, READY_S, 0.5)
        yield s
    finally:
        procs.close()


@pytest.fixture
def session(stack: Stack) -> Iterator[zenoh.Session]:
    with open_session(BusConfig(router=stack.endpoint)) as s:
        yield s


def reset(session, scene: Scene) -> Observation:
    return SimClient(session, "sim").reset(ResetRequest(scene=scene))


def by_color(obs: Observation, color: str) -> int:
    (found,) = [o.id for o in obs.objects if o.color == color]
    return found


def test_put_the_red_block_on_the_blue_one_ends_stacked_in_the_physics(session):
    obs = reset(session, ONE_RED)
    red, blue = by_color(obs, "red"), by_color(obs, "blue")
    with ChatClient(session, "ada") as chat:
        summary = chat.ask("put the red block on the blue one", TURN_S)
    assert summary.intent == "instruction"
    assert summary.instruction == f"Stack <obj_{red}> on <obj_{blue}>."
    final = SimClient(session, "sim").state()
    assert StackGoal(red, blue).holds(final), summary.reply
    assert summary.success is True and summary.executed and summary.plan
    assert summary.scene is not None and StackGoal(red, blue).holds(summary.scene)


def test_a_preference_from_one_turn_is_used_and_cited_in_a_later_one(session):
    obs = reset(session, ONE_RED)
    red = by_color(obs, "red")
    with ChatClient(session, "bo") as chat:
        said = chat.ask("I like red things in the top left corner", TURN_S)
        assert said.intent == "preference" and said.preferences_used
        summary = chat.ask("put the red block where I like it", TURN_S)
    assert [c.text for c in summary.preferences_used] == [
        "I like red things in the top left corner"
    ]
    assert "you said" in summary.explanation and "top left" in summary.explanation
    assert PlaceGoal(red, "top_left").holds(SimClient(session, "sim").state()), summary.reply
    assert summary.success is True


def test_tidy_up_runs_one_instruction_per_rule_and_shows_the_rest_pending(session):
    obs = reset(session, ONE_RED)
    red, blue = by_color(obs, "red"), by_color(obs, "blue")
    events: list[AssistantEvent] = []
    with ChatClient(session, "di") as chat:
        chat.ask("I like red things in the top left corner", TURN_S)
        chat.ask("blue things go in the bottom right corner", TURN_S)
        summary = chat.ask("tidy up", TURN_S, on_event=events.append)
    instructions = [e for e in events if e.kind == "instruction"]
    assert [e.text for e in instructions] == [
        f"Put <obj_{red}> in the top left corner.",
        f"Put <obj_{blue}> in the bottom right corner.",
    ], summary.reply
    # the person sees the second instruction pending while the first one runs
    assert len(instructions[0].pending) == 1 and "bottom right" in instructions[0].pending[0]
    assert instructions[1].pending == []
    assert {c.text for c in summary.preferences_used} == {
        "I like red things in the top left corner",
        "blue things go in the bottom right corner",
    }
    assert "green" in summary.reply  # no rule says where the green cylinder goes


def test_sorting_by_colour_ends_sorted_in_the_physics(session):
    reset(session, FOUR)
    with ChatClient(session, "el") as chat:
        summary = chat.ask("sort the blocks by colour into corners", TURN_S)
    assert summary.intent == "instruction"
    assert summary.instruction.count("Stack") == 2, summary.instruction  # two per colour
    final = SimClient(session, "sim").state()
    assert SortGoal(["blue", "red"]).holds(final), summary.reply
    assert summary.success is True


def test_a_correction_updates_the_profile_and_the_redo_satisfies_it(session, stack):
    obs = reset(session, ONE_RED)
    red = by_color(obs, "red")
    with ChatClient(session, "cy") as chat:
        chat.ask("I like red things in the bottom left corner", TURN_S)
        chat.ask("put the red block where I like it", TURN_S)
        summary = chat.ask("no, reds go bottom right", TURN_S)
    assert summary.intent == "correction"
    assert any(c.source == "correction" for c in summary.preferences_used)
    assert PlaceGoal(red, "bottom_right").holds(SimClient(session, "sim").state()), summary.reply
    shown = stack.procs.run("profile", "show", "--user", "cy", "--json")
    active = json.loads(shown.stdout)["preferences"]
    placements = [p["value"]["target"] for p in active if p["kind"] == "placement"]
    assert placements == [{"region": "bottom_right"}]


def test_a_one_off_correction_is_done_as_said_and_stores_no_rule(session, stack):
    obs = reset(session, ONE_RED)
    red = by_color(obs, "red")
    with ChatClient(session, "cy2") as chat:
        chat.ask("put the red block in the top left corner", TURN_S)
        summary = chat.ask("no, put it in the bottom right instead", TURN_S)
    assert summary.intent == "correction", summary.reply
    assert PlaceGoal(red, "bottom_right").holds(SimClient(session, "sim").state()), summary.reply
    shown = stack.procs.run("profile", "show", "--user", "cy2", "--json")
    assert [p for p in json.loads(shown.stdout)["preferences"] if p["kind"] == "placement"] == []


def test_confirmation_policy_and_brevity_are_honoured(session):
    obs = reset(session, ONE_RED)
    red, blue = by_color(obs, "red"), by_color(obs, "blue")
    with ChatClient(session, "lee") as chat:
        chat.ask("always ask before you move anything", TURN_S)
        chat.ask("keep it brief", TURN_S)
        asked = chat.ask("put the red block on the blue one", TURN_S)
        assert asked.awaiting == "confirmation" and asked.executed == []
        assert "Shall I go ahead?" in asked.reply
        assert not StackGoal(red, blue).holds(SimClient(session, "sim").state())
        done = chat.ask("yes", TURN_S)
    assert done.reply == "Done." and done.success is True
    assert StackGoal(red, blue).holds(SimClient(session, "sim").state())


def test_forget_me_asks_first_then_erases_the_profile(session, stack):
    with ChatClient(session, "max") as chat:
        chat.ask("I like red things in the top left corner", TURN_S)
        asked = chat.ask("forget me", TURN_S)
        assert asked.awaiting == "confirmation"
        assert "max" in stack.procs.run("profile", "export", "--user", "max", "--json").stdout
        done = chat.ask("yes", TURN_S)
        assert "forgotten everything" in done.reply
        known = chat.ask("what do you know about me?", TURN_S)
    assert known.preferences_used == []
    exported = json.loads(stack.procs.run("profile", "export", "--user", "max", "--json").stdout)
    assert exported["preferences"] == [] and exported["messages"] == []


def test_two_users_never_see_each_others_preferences(session):
    reset(session, ONE_RED)
    with ChatClient(session, "dee") as dee, ChatClient(session, "eve") as eve:
        dee.ask("I like red things in the bottom left corner", TURN_S)
        known = eve.ask("what do you know about me?", TURN_S)
        assert known.preferences_used == [] and "anything about you" in known.reply
        attempt = eve.ask("put the red block where I like it", TURN_S)
        assert attempt.executed == [] and attempt.preferences_used == []
        assert "haven't told me" in attempt.reply
        mine = dee.ask("what do you know about me?", TURN_S)
    assert [c.text for c in mine.preferences_used] == [
        "I like red things in the bottom left corner"
    ]


def test_four_people_at_once_take_turns_on_the_one_robot_and_each_job_is_done(session):
    """Issue 15's probe: 8 users at once, 40/40 turns completed but 3/8 instructions done,
    their episodes interleaved on the one robot. Now each job holds the robot; the others
    say they wait, and every instruction is judged on the physics."""
    obs = reset(session, Scene(objects=[
        block("red", 0.1, 0.0), block("blue", -0.1, 0.0), block("green", 0.0, 0.12),
        block("yellow", 0.0, -0.12),
    ]))  # fmt: skip
    asked = {"red": "top_left", "blue": "top_right", "green": "bottom_left",
             "yellow": "bottom_right"}  # fmt: skip
    results: dict[str, object] = {}
    waited: list[str] = []

    def talk(color: str, corner: str) -> None:
        def on_event(event: AssistantEvent) -> None:
            if event.kind == "status" and "Waiting for the robot" in event.text:
                waited.append(color)

        with ChatClient(session, f"p-{color}") as chat:
            text = f"put the {color} block in the {corner.replace('_', ' ')} corner"
            results[color] = chat.ask(text, TURN_S, on_event)

    people = [threading.Thread(target=talk, args=item) for item in asked.items()]
    for p in people:
        p.start()
    for p in people:
        p.join(TURN_S + 30)
    assert set(results) == set(asked)
    assert waited, "nobody had to wait for the robot"
    final = SimClient(session, "sim").state()
    for color, corner in asked.items():
        assert results[color].success, (color, results[color].reply)
        held = PlaceGoal(by_color(obs, color), corner).check(final)
        assert held.ok, (color, held.reason)


def test_an_ambiguous_instruction_gets_a_question_then_the_answer_runs(session):
    obs = reset(session, TWO_RED)
    blue = by_color(obs, "blue")
    left_red = min((o for o in obs.objects if o.color == "red"), key=lambda o: o.position[0])
    with ChatClient(session, "fay") as chat:
        asked = chat.ask("put the red block on the blue one", TURN_S)
        assert asked.awaiting == "clarification" and asked.executed == []
        assert asked.reply.count("red cube") == 2
        done = chat.ask("the left one", TURN_S)
    assert StackGoal(left_red.id, blue).holds(SimClient(session, "sim").state()), done.reply


def test_a_disturbance_mid_episode_is_seen_and_planned_around(session):
    obs = reset(session, FOUR)
    sim = SimClient(session, "sim")
    events: list[AssistantEvent] = []
    moved: list[int] = []

    def on_event(event: AssistantEvent) -> None:
        events.append(event)
        if event.kind == "step_finished" and event.ok and not moved:
            held = int(event.step.split("<obj_")[1].split(">")[0])
            other = next(o.id for o in obs.objects if o.id != held)
            sim.disturb(Disturbance(object=other, kind="move", to=[0.0, 0.0]))
            moved.append(other)

    with ChatClient(session, "kit") as chat:
        chat.ask("sort the blocks by colour into corners", TURN_S, on_event)
    said = [i for i, e in enumerate(events) if e.kind == "status" and "Something moved" in e.text]
    assert moved and said, [e.text for e in events if e.kind == "status"]
    scene = next(e.observation for e in events[: said[0]][::-1] if e.kind == "scene")
    assert W.distance_xy(W.by_id(scene, moved[0]).position, [0.0, 0.0]) < 0.03


FUZZ_USER = "fuzz"


FUZZ_FIELDS = (
    "text", "objects", "seed", "scene", "instruction", "observation", "steps", "question",
    "message_id", "profile", "operations", "camera", "size", "object",
)  # fmt: skip
FUZZ_EXAMPLES = 24  # generated payloads, each sent to every key (the explicit ones come on top)


def _json_values() -> st.SearchStrategy:
    """Any JSON our schemas might half-recognise: their field names with values of the
    wrong type, NaN and infinities, nested lists and objects."""
    leaves = st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=12)
    names = st.sampled_from(FUZZ_FIELDS) | st.text(max_size=6)

    def nested(inner: st.SearchStrategy) -> st.SearchStrategy:
        return st.lists(inner, max_size=3) | st.dictionaries(names, inner, max_size=4)

    return st.recursive(leaves, nested, max_leaves=10)


FUZZ_PAYLOADS = st.binary(max_size=64) | _json_values().map(lambda v: json.dumps(v).encode())
KNOWN_BAD = (  # always tried: the probe's worst cases
    b"", b"\xff\xfe\x00", b"not json", b"{" * 40, b"[" * 5000 + b"]" * 5000,
    json.dumps({"text": "y" * 70_000}).encode(), b'{"seed": NaN, "objects": Infinity}',
    b'{"instruction": -1e309, "observation": {"kind": "free_text"}}',
)  # fmt: skip


def test_fuzzed_payloads_on_every_key_get_an_error_and_every_service_keeps_serving(session):
    """Every queryable answers each hypothesis-generated payload (and the probe's worst
    cases) with an error reply that says what was wrong (never an internal error, never
    silence), every subscriber drops what it cannot read, and afterwards each service
    still does its job. Derandomized and bounded: every run sends the same payloads."""
    queryables = [keys.sim("sim", leaf) for leaf in ("reset", "skill", "state", "frame")]
    queryables += [keys.model(leaf) for leaf in ("step", "plan", "answer")]
    queryables += [keys.profiles(FUZZ_USER, op) for op in sorted(keys.PROFILE_OPERATIONS)
                   if op != "changed"]  # fmt: skip
    subscribers = (keys.sim("sim", "disturb"), keys.assistant(FUZZ_USER, "in"))
    sent, answered, internal = [], 0, []

    @settings(max_examples=FUZZ_EXAMPLES, derandomize=True, database=None, deadline=None,
              suppress_health_check=list(HealthCheck))  # fmt: skip
    @given(payload=FUZZ_PAYLOADS)
    def every_key_refuses(payload: bytes) -> None:
        nonlocal answered
        sent.append(payload)
        for key in queryables:
            replies = list(session.get(key, payload=payload, timeout=10.0))
            assert len(replies) == 1, (key, payload[:60], "no reply")
            if replies[0].err is None:
                continue  # a payload that happens to be a valid request ("{}" for state)
            answered += 1
            error = json.loads(replies[0].err.payload.to_bytes())["error"]
            if "internal error" in error:
                internal.append((key, payload[:80], error[:200]))
        for key in subscribers:
            session.put(key, payload)

    for known in KNOWN_BAD:
        every_key_refuses = example(payload=known)(every_key_refuses)
    every_key_refuses()
    assert not internal, internal
    assert len(sent) >= len(KNOWN_BAD) + FUZZ_EXAMPLES // 2, len(sent)
    assert answered >= len(sent) * len(queryables) // 2
    obs = reset(session, ONE_RED)
    assert ModelClient(session).answer(f"What colour is {obs.objects[0].entity}?", obs)
    assert ProfilesClient(session, FUZZ_USER).get().user == FUZZ_USER
    with ChatClient(session, FUZZ_USER) as chat:
        assert "red cube" in chat.ask("what do you see?", TURN_S).reply


def test_garbage_gets_an_error_event_and_the_assistant_keeps_serving(session):
    reset(session, ONE_RED)
    with ChatClient(session, "gus") as chat:
        session.put(
            keys.assistant("gus", "in"),
            b"\xff not json",
            encoding=zenoh.Encoding("application/json;tt.ChatMessage/1"),
        )
        event = chat.events.get(timeout=20)
        assert event.kind == "error" and "cannot read" in event.text
        long = ChatMessage(text="x" * 5000, message_id="long1", sent_at=time.time())
        session.put(keys.assistant("gus", "in"), encode(long))
        event = chat.events.get(timeout=20)  # the refusal names the message it refuses
        assert event.kind == "error" and event.message_id == "long1", event
        assert "message too long" in event.text
        future = ChatMessage(
            text="I like red things in the top right corner", message_id="fut1", sent_at=1e18
        )  # a client's broken clock
        session.put(keys.assistant("gus", "in"), encode(future))
        while (e := chat.events.get(timeout=TURN_S)).kind != "done" or e.message_id != "fut1":
            pass
        used = chat.ask("put the red block where I like it", TURN_S)
        assert used.preferences_used, used.reply  # used, and dated by the assistant's clock
        assert all(c.said_at < time.time() + 60 for c in used.preferences_used)
        odd = chat.ask("🙃 ??? 12345 <obj_99> DROP TABLE", TURN_S)
        assert odd.reply  # a sensible reply, not a crash
        fine = chat.ask("what do you see?", TURN_S)
    assert "red cube" in fine.reply


def test_stop_cancels_a_running_episode_between_steps(session):
    reset(session, FOUR)
    stop_ids: list[str] = []

    with ChatClient(session, "ivy") as chat:

        def on_event(event: AssistantEvent) -> None:
            if event.kind == "step_started" and not stop_ids:
                stop_ids.append(chat.send("stop"))

        sorting = chat.ask("sort the blocks by colour into corners", TURN_S, on_event)
        stopped = None
        while stopped is None:
            event = chat.events.get(timeout=TURN_S)
            if event.kind == "done" and event.message_id == stop_ids[0]:
                stopped = event.summary
    assert sorting.success is False and sorting.reply.startswith("Stopped")
    assert len(sorting.executed) < 4, sorting.executed
    assert stopped.intent == "cancel" and stopped.reply == "Stopped."


def test_giving_up_on_a_turn_stops_it_and_forged_events_do_not_end_it(session):
    """Issue 15's probe: `ask --timeout` gave up but the robot kept moving, and a forged
    `done` without a message id was printed as the turn's outcome. The job is a sort and
    then a tower (seven sub-tasks), so it runs well past the half second it is given up
    after: a sort alone took about that long on a fast day and finished before the stop
    reached it (eight blocks instead fail fast: the model plans worst at eight). The queued
    message is sent and cancelled as soon as the job is received (from a second window of
    the same person's), so it is still waiting behind the job whatever the speed."""
    reset(session, FOUR)
    forged = AssistantEvent(
        user="kit", message_id="", seq=0, kind="done", at=0.0,
        summary=TurnSummary(user="kit", message_id="", reply="forged", intent="instruction",
                            success=True),
    )  # fmt: skip
    queued: list[str] = []
    with ChatClient(session, "kit") as chat, ChatClient(session, "kit") as other:

        def forge(event: AssistantEvent) -> None:
            if event.kind == "received" and not queued:
                session.put(keys.assistant("kit", "events"), encode(forged))
                queued.append(other.send("what do you see?"))  # waits behind the sort
                other.cancel(queued[0])

        with pytest.raises(AssistantUnavailable, match="asked it to stop the turn"):
            chat.ask("sort the blocks by colour into corners, then stack all the blocks into one "
                     "tower", 0.5, forge)  # fmt: skip
        sorting = dropped = None
        while sorting is None:
            event = chat.events.get(timeout=TURN_S)
            if event.kind == "done" and event.message_id and event.message_id != queued[0]:
                sorting = event.summary
        while dropped is None:
            event = other.events.get(timeout=TURN_S)
            if event.kind == "done" and event.message_id == queued[0]:
                dropped = event.summary
    # on a busy machine the cancel may reach the turn before it started: dropped then
    assert sorting.reply.startswith(("Stopped", "Cancelled before I started")), sorting.reply
    assert sorting.success is not True, sorting.reply  # stopped before the sort was done
    assert dropped.reply == 'Cancelled before I started on "what do you see?".'


def test_a_missing_simulator_is_named_plainly(session):
    with ChatClient(session, "jo", robot="nosuch") as chat:
        summary = chat.ask("what do you see?", TURN_S)
    assert "the simulator (robot nosuch) is not available" in summary.reply


def _stack_while_killing(session, user: str, victim, restart) -> tuple[list, list]:
    """ "put the red block on the blue one", ``victim`` (a process) killed -9 after the first
    step, ``restart`` called once the turn says it is not answering: (result, events)."""
    events: list[AssistantEvent] = []
    killed = threading.Event()

    def on_event(event: AssistantEvent) -> None:
        events.append(event)
        if event.kind == "step_finished" and not killed.is_set():
            os.killpg(victim().pid, signal.SIGKILL)
            killed.set()

    with ChatClient(session, user) as chat:
        result: list = []
        worker = threading.Thread(
            target=lambda: result.append(
                chat.ask("put the red block on the blue one", TURN_S, on_event)
            )
        )
        worker.start()
        wait_until(
            lambda: any(e.kind == "status" and "not answering" in e.text for e in events), 60, 0.1
        )
        restart()
        worker.join(TURN_S)
    return result, events


def test_the_model_host_killed_mid_episode_is_reported_then_work_resumes(session, stack):
    obs = reset(session, ONE_RED)
    red, blue = by_color(obs, "red"), by_color(obs, "blue")
    result, events = _stack_while_killing(session, "hal", lambda: stack.model, stack.start_model)
    statuses = [e.text for e in events if e.kind == "status"]
    assert any("model host is not answering" in s for s in statuses), statuses
    assert any("back" in s for s in statuses), statuses
    assert result and result[0].success is True, result
    assert StackGoal(red, blue).holds(SimClient(session, "sim").state())


def test_a_sim_restarted_mid_episode_stops_the_job_instead_of_acting_on_a_new_table(session, stack):
    """Issue 15's probe: a restarted sim comes back with its seed scene, and the executor
    carried on by object id and reported "Done" for a table that showed something else."""
    reset(session, ONE_RED)
    result, events = _stack_while_killing(session, "ian", lambda: stack.sim, stack.start_sim)
    assert result and result[0].success is not True, result
    assert "was reset or restarted" in result[0].reply, result[0].reply
    steps = [e for e in events if e.kind == "step_finished"]
    assert len(steps) == 1, steps  # nothing ran on the new table


def test_an_assistant_that_dies_mid_turn_fails_the_ask_at_once_and_comes_back(session, stack):
    """Issue 15's chaos: a turn whose assistant died waited out its whole timeout. The
    client watches the assistant's liveliness and says at once that the turn is lost."""
    reset(session, FOUR)
    with ChatClient(session, "kim") as chat:

        def kill(event: AssistantEvent) -> None:
            if event.kind == "step_started":
                os.killpg(stack.assistant.pid, signal.SIGKILL)  # type: ignore[attr-defined]

        started = time.monotonic()
        with pytest.raises(AssistantUnavailable, match="went away during this turn"):
            chat.ask("sort the blocks by colour into corners", TURN_S, kill)
        assert time.monotonic() - started < 60
        stack.start_assistant()
        wait_until(chat.assistant_alive, READY_S, 0.5)
        again = chat.ask("what do you see?", TURN_S)
    assert again.reply and again.intent == "question"


def test_bench_e2e_json_has_its_figures(stack):
    run = stack.procs.run("bench", "e2e", "--conversations", "4", "--json", timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    bench = json.loads(run.stdout)
    assert_documented_keys("e2e", bench)  # the README's keys, nested ones too
    assert bench["conversations"] == 4 and len(bench["details"]) == 4
    assert set(bench["first_skill_ms"]) == {"p50", "p99", "n"}
    assert bench["first_skill_baseline_ms"]["n"] > 0
    assert set(bench["episode_s"]) == {"stack", "sort"}
    assert 0.0 <= bench["success_rate"] <= 1.0 and 0.0 <= bench["direct_success_rate"] <= 1.0
    assert set(bench["success_by_kind"]) == {"stack", "place", "preference", "sort"}


def test_a_message_said_while_the_stack_starts_waits_for_the_profiles_service(tmp_path):
    """The first thing said to a stack that is still starting is not answered without the
    person's preferences: the turn waits for the profiles service and then stores it."""
    endpoint = free_endpoint()
    procs = Processes(stack_env(endpoint, tmp_path / "profiles.db"))
    try:
        procs.tabletalk("router", stdout=None, stderr=None)
        wait_listening(int(endpoint.rsplit(":", 1)[1]))
        for argv in (("sim", "--publish-hz", "0", "--camera-hz", "0"), ("model",), ("assistant",)):
            procs.tabletalk(*argv)
        with open_session(BusConfig(router=endpoint)) as session:
            up = {"router", "sim", "model", "assistant"}
            wait_until(lambda: {x.role for x in list_alive(session)} >= up, READY_S, 0.5)
            events: list[AssistantEvent] = []
            summaries = []
            with ChatClient(session, "fay") as chat:
                text = "I like red things in the top left corner"
                said = threading.Thread(
                    target=lambda: summaries.append(chat.ask(text, TURN_S, events.append))
                )
                said.start()
                wait_until(lambda: any(e.kind == "status" for e in events), READY_S, 0.1)
                procs.tabletalk("profiles")  # only now: the turn is already waiting for it
                said.join(TURN_S)
            (summary,) = summaries
        statuses = [e.text for e in events if e.kind == "status"]
        assert statuses[0].startswith("Waiting for the profiles service"), statuses
        assert summary.intent == "preference", summary.reply
        assert [c.text for c in summary.preferences_used] == [
            "I like red things in the top left corner"
        ]
        shown = procs.run("profile", "show", "--user", "fay", "--json")
        assert "I like red things in the top left corner" in shown.stdout
    finally:
        procs.close()


# --- issue 13: people's ways of asking, judged on the physics --------------------------------

THREE_REDS = Scene(
    objects=[
        block("red", -0.2, 0.08),
        block("red", 0.0, 0.08),
        block("red", 0.2, 0.08),
        block("blue", 0.05, -0.12),
    ]
)


def test_two_actions_in_one_message_both_hold_in_the_physics(session):
    obs = reset(session, ONE_RED)
    red, blue, green = (by_color(obs, c) for c in ("red", "blue", "green"))
    with ChatClient(session, "ana") as chat:
        summary = chat.ask(
            "stick the red one onto the blue one please, then move the green cylinder to the "
            "top right",
            TURN_S,
        )
    assert summary.understood_by == "model" and summary.instruction.count(";") == 1
    final = SimClient(session, "sim").state()
    assert StackGoal(red, blue).holds(final), summary.reply
    assert PlaceGoal(green, "top_right").holds(final), summary.reply
    assert summary.success is True


def test_it_across_turns_is_the_object_the_last_job_moved(session):
    obs = reset(session, ONE_RED)
    red, blue = by_color(obs, "red"), by_color(obs, "blue")
    with ChatClient(session, "ben") as chat:
        held = chat.ask("lift the red block", TURN_S)
        assert held.success is True, held.reply
        on = chat.ask("now put it on the blue one", TURN_S)
    assert on.instruction == f"Stack <obj_{red}> on <obj_{blue}>.", on.reply
    assert StackGoal(red, blue).holds(SimClient(session, "sim").state()), on.reply


def test_the_same_again_with_another_block_goes_on_top(session):
    obs = reset(session, ONE_RED)
    red, blue, green = (by_color(obs, c) for c in ("red", "blue", "green"))
    with ChatClient(session, "bea") as chat:
        chat.ask("put the red block on the blue one", TURN_S)
        again = chat.ask("do the same with the green one", TURN_S)
    # the same place as before: on the blue block, so on top of the red one standing there
    assert again.instruction == f"Stack <obj_{green}> on <obj_{red}>.", again.reply
    assert "not on" in again.reply or again.success is True, again.reply  # said, not hidden
    final = SimClient(session, "sim").state()
    assert TowerGoal((blue, red, green)).holds(final), again.reply


def test_stack_everything_into_one_tower(session):
    obs = reset(session, ONE_RED)
    ids = {o.id for o in obs.objects}
    with ChatClient(session, "cat") as chat:
        summary = chat.ask("stack all the blocks into one tower", TURN_S)
    assert summary.success is True or "not on" in summary.reply, summary.reply
    final = SimClient(session, "sim").state()
    below = {o.id: o.resting_on for o in final.objects}
    assert len([i for i in ids if below[i] is None]) == 1, (below, summary.reply)
    assert summary.success is True


def test_undo_puts_the_block_back_at_the_point_it_came_from(session):
    """The red block starts at no named spot: undo plans l2's `place … at [x, y]` there (the
    corner and on-an-object cases are composed the same way: agents/tests/test_dialogue)."""
    obs = reset(session, ONE_RED)
    red, blue = by_color(obs, "red"), by_color(obs, "blue")
    with ChatClient(session, "dan") as chat:
        chat.ask("put the red block on the blue one", TURN_S)
        assert StackGoal(red, blue).holds(SimClient(session, "sim").state())
        summary = chat.ask("put it back where it was", TURN_S)
    assert summary.intent == "undo", summary.reply
    final = SimClient(session, "sim").state()
    start = W.by_id(obs, red).position
    assert PointGoal(red, (start[0], start[1])).holds(final), summary.reply
    assert not StackGoal(red, blue).holds(final)


def test_an_ordinal_reference_picks_that_block(session):
    obs = reset(session, THREE_REDS)
    reds = sorted((o for o in obs.objects if o.color == "red"), key=lambda o: o.position[0])
    blue = by_color(obs, "blue")
    with ChatClient(session, "eli") as chat:
        summary = chat.ask("put the second red block from the left on the blue one", TURN_S)
    assert StackGoal(reds[1].id, blue).holds(SimClient(session, "sim").state()), summary.reply


def test_a_reference_by_relation_picks_that_block(session):
    obs = reset(session, TWO_RED)
    left = min((o for o in obs.objects if o.color == "red"), key=lambda o: o.position[0])
    blue = by_color(obs, "blue")
    with ChatClient(session, "eve") as chat:
        summary = chat.ask("stack the red block left of the blue one on the blue one", TURN_S)
    assert StackGoal(left.id, blue).holds(SimClient(session, "sim").state()), summary.reply


def test_a_place_relative_to_another_object_ends_there_in_the_physics(session):
    """ "left of the blue one": the model plans l2's `place … at [x, y]` at the free point the
    assistant computed; the physics must show the relation, and the anchor unmoved."""
    obs = reset(session, ONE_RED)
    red, blue = by_color(obs, "red"), by_color(obs, "blue")
    with ChatClient(session, "fin") as chat:
        summary = chat.ask("put the red cube to the left of the blue one", TURN_S)
    final = SimClient(session, "sim").state()
    assert RelativeGoal(red, "left_of", blue).holds(final), summary.reply
    before, after = W.by_id(obs, blue).position, W.by_id(final, blue).position
    assert W.distance_xy(before, after) < 0.01 and summary.success is True, summary.reply


def test_a_nudge_a_little_moves_part_of_the_way_in_the_physics(session):
    """ "a little to the left": the block ends about LITTLE_MOVE nearer the left edge's point
    (planned as l2's `place … at [x, y]`), not at it."""
    obs = reset(session, Scene(objects=[block("red", 0.15, -0.05), block("blue", -0.15, 0.1)]))
    red = by_color(obs, "red")
    with ChatClient(session, "gus") as chat:
        summary = chat.ask("nudge the red block a little to the left", TURN_S)
    final = SimClient(session, "sim").state()
    start, end = W.by_id(obs, red).position, W.by_id(final, red).position
    left = obs.regions["left"]
    nearer = W.distance_xy(start, left) - W.distance_xy(end, left)
    assert summary.success is True, summary.reply
    assert abs(nearer - T.LITTLE_MOVE) <= T.POINT_TOLERANCE, (nearer, summary.reply)
    assert not PlaceGoal(red, "left").holds(final), summary.reply


def test_scene_questions_are_answered_from_the_observation(session):
    obs = reset(session, ONE_RED)
    nearest = min(obs.objects, key=lambda o: W.distance_xy(o.position, obs.regions["bottom"]))
    with ChatClient(session, "gil") as chat:
        count = chat.ask("how many blocks are on the table?", TURN_S)
        there = chat.ask("is there a red block?", TURN_S)
        absent = chat.ask("is there a purple ball?", TURN_S)
        closest = chat.ask("which block is closest to me?", TURN_S)
        holding = chat.ask("what are you holding?", TURN_S)
        other = chat.ask("is the red block heavier than the blue one?", TURN_S)
    assert count.reply.startswith('I see 3 that fit "blocks'), count.reply
    assert there.reply.startswith("Yes: the big red cube"), there.reply
    assert absent.reply.startswith("No, I don't see"), absent.reply
    assert nearest.entity in closest.reply, closest.reply
    assert holding.reply == "I'm not holding anything."
    assert other.reply.startswith("I can't tell"), other.reply
