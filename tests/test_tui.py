"""The app against a live stack (router, sim, model host, profiles, assistant as real
processes), driven by Textual's Pilot; and `tabletalk up` in a pseudo-terminal."""

from __future__ import annotations

import asyncio
import fcntl
import os
import pty
import re
import select
import signal
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest

from bus.chat import ChatClient
from bus.session import ROUTER_ENV, BusConfig, open_session
from bus.sim_client import SimClient
from tabletalk.local_graph import free_endpoint
from tasks.goals import StackGoal
from tests.conftest import REPO
from tests.test_assistant import ONE_RED, by_color, reset, stack  # noqa: F401  (the fixture)
from tui.app import TabletalkApp
from tui.widgets import ProfileTable

PILOT_WAIT_S = 60.0
LAUNCH_WAIT_S = 120.0


async def until(pilot, predicate, timeout_s: float = PILOT_WAIT_S) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"the app did not get there within {timeout_s} s")
        await pilot.pause(0.1)


async def type_line(pilot, text: str) -> None:
    for ch in text:
        await pilot.press("space" if ch == " " else ch)
    await pilot.press("enter")


def test_an_instruction_shows_its_plan_and_steps_completing(stack):  # noqa: F811
    asyncio.run(_instruction_shows_plan(stack))


async def _instruction_shows_plan(stack) -> None:  # noqa: F811
    config = BusConfig(router=stack.endpoint)
    with open_session(config) as session:
        obs = reset(session, ONE_RED)
        red, blue = by_color(obs, "red"), by_color(obs, "blue")
        app = TabletalkApp(config, "pia", "sim")
        async with app.run_test(size=(100, 30)) as pilot:
            await until(pilot, lambda: app.bridge.ready.is_set() and app.alive.get("assistant"))
            await type_line(pilot, "put the blue block on the red one")
            await until(pilot, lambda: app.latency.startswith("first step"))
            steps = app.plan.steps
            assert app.plan.instruction == f"Stack <obj_{blue}> on <obj_{red}>."
            assert steps and all(s.state == "done" for s in steps), steps
            # pia has no preferences: the plan does as asked and cites none
            assert "as you asked" in app.plan.explanation, app.plan.explanation
            assert "because" not in app.plan.explanation, app.plan.explanation
            scene = str(app.query_one("#scene").render())
            assert "on 1" in scene or f"on {red}" in scene, scene  # the legend shows the stack
        assert StackGoal(blue, red).holds(SimClient(session, "sim").state())


def test_switching_user_shows_that_users_profile(stack):  # noqa: F811
    asyncio.run(_switching_user(stack))


async def _switching_user(stack) -> None:  # noqa: F811
    config = BusConfig(router=stack.endpoint)
    with open_session(config) as session, ChatClient(session, "quinn") as chat:
        chat.ask("I like green things in the top right corner", 60)
    app = TabletalkApp(config, "rae", "sim")
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: app.bridge.ready.is_set())
        table = app.query_one("#profile", ProfileTable)
        await pilot.pause(0.5)
        assert table.preferences == []
        await type_line(pilot, "/user quinn")
        await until(pilot, lambda: bool(table.preferences))
        assert [p.words for p in table.preferences] == [
            "I like green things in the top right corner"
        ]
        assert app.query_one("#profile").border_title == "profile · quinn"


def test_a_preference_deleted_in_the_panel_is_gone_from_the_profile(stack):  # noqa: F811
    asyncio.run(_delete_preference(stack))


async def _delete_preference(stack) -> None:  # noqa: F811
    config = BusConfig(router=stack.endpoint)
    with open_session(config) as session, ChatClient(session, "tam") as chat:
        chat.ask("I like red things in the top left corner", 60)
        chat.ask("never stack more than two high", 60)
    app = TabletalkApp(config, "tam", "sim")
    async with app.run_test(size=(100, 30)) as pilot:
        table = app.query_one("#profile", ProfileTable)
        await until(pilot, lambda: len(table.preferences) == 2)
        await pilot.press("f3")
        first = table.preferences[0].words
        await pilot.press("d")
        await until(pilot, lambda: len(table.preferences) == 1)
        assert first not in [p.words for p in table.preferences]
    shown = stack.procs.run("profile", "show", "--user", "tam", "--json")
    assert first not in shown.stdout and "never stack more than two high" in shown.stdout


def test_a_service_going_down_shows_in_the_status_bar_and_chat(stack):  # noqa: F811
    asyncio.run(_service_down(stack))


async def _service_down(stack) -> None:  # noqa: F811
    app = TabletalkApp(BusConfig(router=stack.endpoint), "sol", "sim")
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: bool(app.alive.get("model")))
        os.killpg(stack.model.pid, signal.SIGKILL)
        await until(pilot, lambda: not app.alive.get("model"))
        chat = " ".join(str(w.source) for w in app.query("#messages Markdown"))
        assert "The **model** service went away" in chat
        assert "○ model" in str(app.query_one("#status").render())
        stack.start_model()
        await until(pilot, lambda: bool(app.alive.get("model")))
        await type_line(pilot, "what do you see?")  # the app kept working throughout
        await until(
            pilot,
            lambda: "I see" in " ".join(str(w.source) for w in app.query("#messages Markdown")),
        )
        assert "● model" in str(app.query_one("#status").render())


def _processes_with(marker: str) -> list[int]:
    """Pids whose environment holds ``marker`` (our private router endpoint)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and int(entry.name) != os.getpid():
            try:
                if marker.encode() in (entry / "environ").read_bytes():
                    found.append(int(entry.name))
            except OSError:
                continue
    return found


def test_tabletalk_up_draws_the_app_runs_an_instruction_and_q_quits_cleanly(tmp_path):
    endpoint = free_endpoint()
    env = {
        **os.environ,
        ROUTER_ENV: endpoint,
        "TERM": "xterm-256color",
        "COLUMNS": "80",
        "LINES": "24",
        "TABLETALK_PROFILES_DB": str(tmp_path / "profiles.db"),
        "XDG_STATE_HOME": str(tmp_path),
        "XDG_CACHE_HOME": str(tmp_path),
    }
    env.pop("TABLETALK_PARENT_PID", None)
    main, child = pty.openpty()
    fcntl.ioctl(child, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
    process = subprocess.Popen(
        [sys.executable, "-m", "tabletalk", "up"],
        stdin=child,
        stdout=child,
        stderr=child,
        env=env,
        cwd=REPO,
        start_new_session=True,
    )
    os.close(child)
    seen = b""
    try:

        def drain(seconds: float, until=lambda: False) -> None:
            """Read what the app draws (a terminal nobody reads blocks the app)."""
            nonlocal seen
            deadline = time.monotonic() + seconds
            while time.monotonic() < deadline and not until():
                ready, _, _ = select.select([main], [], [], 0.2)
                if ready:
                    try:
                        seen += os.read(main, 65536)
                    except OSError:
                        return

        for needle in (b"say something", b"assistant"):  # the input's placeholder, the status bar
            drain(LAUNCH_WAIT_S, lambda n=needle: n in seen or process.poll() is not None)
            assert needle in seen, f"no {needle!r} on the terminal: {seen[-800:]!r}"
        os.write(main, b"put the blue block on the red one\r")  # sent once the assistant is up
        drain(LAUNCH_WAIT_S, lambda: b"Done" in seen or process.poll() is not None)
        assert b"Done" in seen, f"no reply on the terminal: {seen[-800:]!r}"
        screen = re.sub(r"\x1b\[[0-9;?<>=$]*[a-zA-Z~]", " ", seen.decode(errors="replace"))
        assert re.search(r"blue\s+cube\s+on\s+\d", screen), screen[-2000:]  # the map's legend
        drain(1.0)
        os.write(main, b"q")
        drain(60, lambda: process.poll() is not None)  # ends early once the terminal closes
        assert process.wait(timeout=60) == 0, seen[-800:]
        deadline = time.monotonic() + 15
        while _processes_with(endpoint) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert _processes_with(endpoint) == [], "services left running after quitting"
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
        for pid in _processes_with(endpoint):
            os.kill(pid, signal.SIGKILL)
        os.close(main)
