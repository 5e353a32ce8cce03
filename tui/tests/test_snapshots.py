"""Snapshots of the main screens at 80x24, drawn from a real sim observation and the events
of a real turn's shape (no bus: the app is given its data the way the bridge gives it).
Update after a deliberate change with `pytest tui/tests --snapshot-update`; the README's
screenshot is the main screen's SVG."""

from __future__ import annotations

import os
import time

import pytest

from bus.assistant_messages import AssistantEvent, Citation, TurnSummary
from bus.liveliness import LiveService
from bus.preference_values import Placement, Subject, Target
from bus.profile_messages import Preference
from bus.session import BusConfig
from bus.sim_messages import ResetRequest, Scene, SceneObject
from sim_host.env import TabletopEnv
from tui.app import TabletalkApp
from tui.bridge import CameraFrame, ChatEvent, SceneUpdate, ServiceChange

SAID_AT = 1797100000.0  # a fixed moment, so the profile's dates do not change


@pytest.fixture(scope="module", autouse=True)
def utc():
    old = os.environ.get("TZ")
    os.environ["TZ"] = "UTC"
    time.tzset()
    yield
    if old is None:
        os.environ.pop("TZ")
    else:
        os.environ["TZ"] = old
    time.tzset()


@pytest.fixture(scope="module")
def scene():
    env = TabletopEnv("snapshot")
    try:
        blocks = [
            SceneObject(kind="block", color="red", shape="cube", size="large", position=p)
            for p in ([-0.3, 0.2],)
        ]
        blocks += [
            SceneObject(
                kind="block", color="blue", shape="cube", size="large", position=[-0.1, -0.08]
            ),
            SceneObject(
                kind="block", color="green", shape="cylinder", size="large", position=[0.15, 0.1]
            ),
        ]
        obs = env.reset_request(ResetRequest(scene=Scene(objects=blocks)))
        rgb, _ = env.render(64, 64, "top", segmentation=False)
        return obs, rgb
    finally:
        env.close()


def event(kind: str, seq: int, **fields) -> AssistantEvent:
    return AssistantEvent(user="sam", message_id="m1", seq=seq, kind=kind, at=SAID_AT, **fields)


def fill(app: TabletalkApp, scene_and_frame, events: int | None = None) -> None:
    """The app after a real turn's first ``events`` events (all of them by default)."""
    scene, rgb = scene_and_frame
    app.query_one("#say").cursor_blink = False  # a blinking cursor makes the picture random
    app.post_message(CameraFrame(rgb))
    for role in ("router", "sim", "model", "profiles", "assistant"):
        app.post_message(ServiceChange(LiveService(role, "x"), True))
    app.model_version = "0343650f5601"
    app.post_message(SceneUpdate(scene))
    pref = Preference(
        id=1,
        kind="placement",
        key="placement:color=red",
        value=Placement(subject=Subject(color="red"), target=Target(region="top_left")),
        words="I like red things in the top left corner",
        source="stated",
        confidence=1.0,
        valid_from=SAID_AT,
        said_at=SAID_AT,
    )
    app.query_one("#profile").show([pref])
    app.say_user("put the red block where I like it")
    because = 'because on 12 Dec you said: "I like red things in the top left corner"'
    for e in [
        event("instruction", 1, text="Put <obj_1> in the top left corner."),
        event("plan", 2, plan=["pick <obj_1>"]),
        event("step_started", 3, step="pick <obj_1>"),
        event("step_finished", 4, step="pick <obj_1>", ok=True),
        event("plan", 5, plan=["pick <obj_1>", "place <obj_1> at top_left"]),
        event("step_started", 6, step="place <obj_1> at top_left"),
        event("step_finished", 7, step="place <obj_1> at top_left", ok=True),
        event(
            "explanation",
            8,
            text=f"Done: put the big red cube (<obj_1>) in the top left corner, {because}.",
        ),
        event(
            "reply",
            9,
            text=f"Done: put the big red cube (<obj_1>) in the top left corner, {because}.",
        ),
        event(
            "done",
            10,
            summary=TurnSummary(
                user="sam",
                message_id="m1",
                reply="Done",
                intent="instruction",
                preferences_used=[
                    Citation(id=1, text=pref.words, source="stated", said_at=SAID_AT)
                ],
                elapsed_s=0.41,
            ),
        ),
    ][:events]:
        app.post_message(ChatEvent(e))


def make_app() -> TabletalkApp:
    return TabletalkApp(BusConfig(router="tcp/127.0.0.1:7447"), "sam", "sim", connect=False)


def test_main_screen(snap_compare, scene):
    async def run_before(pilot) -> None:
        fill(pilot.app, scene)
        await pilot.pause(0.3)

    assert snap_compare(make_app(), terminal_size=(80, 24), run_before=run_before)


def test_plan_in_progress(snap_compare, scene):
    """A "tidy up" with two rules: the first instruction's first step running, the second
    instruction pending."""

    async def run_before(pilot) -> None:
        app = pilot.app
        fill(app, scene, events=0)
        app.say_user("tidy up")
        blue = "the big blue cube (<obj_2>)"
        for e in [
            event("instruction", 1, text="Put <obj_1> in the top left corner.",
                  pending=[f"put {blue} in the bottom right corner"]),
            event("plan", 2, plan=["pick <obj_1>"]),
            event("step_started", 3, step="pick <obj_1>"),
        ]:  # fmt: skip
            app.post_message(ChatEvent(e))
        await pilot.pause(0.3)

    assert snap_compare(make_app(), terminal_size=(80, 24), run_before=run_before)


def test_help_screen(snap_compare, scene):
    async def run_before(pilot) -> None:
        fill(pilot.app, scene)
        await pilot.pause(0.1)
        pilot.app.command("/help")
        await pilot.pause(0.3)

    assert snap_compare(make_app(), terminal_size=(100, 30), run_before=run_before)


def test_camera_view(snap_compare, scene):
    async def run_before(pilot) -> None:
        fill(pilot.app, scene)
        await pilot.pause(0.1)
        await pilot.press("f2")
        await pilot.pause(0.3)

    assert snap_compare(make_app(), terminal_size=(80, 24), run_before=run_before)
