"""What the app does with a message said before the services it needs are up: held while
the stack starts (the first turn would otherwise go without preferences, or wait on a model
still loading), then sent in order; after the start-up grace only the assistant is waited
for, and the assistant itself says which part is missing. No bus here: the app is given
liveliness the way the bridge gives it, and ``send`` is where the bus would start."""

from __future__ import annotations

import asyncio
import time

from bus.liveliness import LiveService
from bus.session import BusConfig
from tui.app import STARTUP_GRACE_S, TabletalkApp
from tui.bridge import ServiceChange


def test_a_message_waits_for_the_stack_to_start_then_goes_in_order():
    asyncio.run(_outbox())


async def _outbox() -> None:
    app = TabletalkApp(BusConfig(router="tcp/127.0.0.1:7447"), "sam", "sim", connect=False)
    sent: list[str] = []
    async with app.run_test(size=(80, 24)) as pilot:
        app.send = sent.append  # where the bus would start: only the order is checked here
        app.post_message(ServiceChange(LiveService("assistant", "a"), True))
        await pilot.pause(0.1)
        app.deliver("put the red block where I like it")
        app.deliver("thanks")
        await pilot.pause(0.1)
        chat = " ".join(str(w.source) for w in app.query("#messages Markdown"))
        assert sent == [] and "Waiting for sim, model, profiles to start" in chat, chat
        for role in ("sim", "model"):
            app.post_message(ServiceChange(LiveService(role, "x"), True))
        await pilot.pause(0.1)
        assert sent == []
        app.post_message(ServiceChange(LiveService("profiles", "x"), True))
        await pilot.pause(0.1)
        assert sent == ["put the red block where I like it", "thanks"]
        # long after the start, a service that is down no longer holds a message
        app.post_message(ServiceChange(LiveService("model", "x"), False))
        await pilot.pause(0.1)
        app.started = time.monotonic() - STARTUP_GRACE_S - 1
        app.deliver("what do you see?")
        assert sent[-1] == "what do you see?"
        app.post_message(ServiceChange(LiveService("assistant", "a"), False))
        await pilot.pause(0.1)
        app.deliver("hello?")  # without an assistant it would be lost: held
        assert sent[-1] == "what do you see?" and app.outbox == ["hello?"]
