"""What the app does with a message said while no assistant is alive: a message published
then would be lost, so it is held and sent, in order, once the assistant is up (the
assistant then waits for the services a turn uses while the stack starts). No bus here:
the app is given liveliness the way the bridge gives it, and ``send`` is where the bus
would start."""

from __future__ import annotations

import asyncio

from bus.liveliness import LiveService
from bus.session import BusConfig
from tui.app import TabletalkApp
from tui.bridge import ServiceChange


def test_a_message_said_before_the_assistant_is_up_is_held_then_sent_in_order():
    asyncio.run(_outbox())


async def _outbox() -> None:
    app = TabletalkApp(BusConfig(router="tcp/127.0.0.1:7447"), "sam", "sim", connect=False)
    sent: list[str] = []
    async with app.run_test(size=(80, 24)) as pilot:
        app.send = sent.append  # where the bus would start: only the order is checked here
        app.deliver("put the red block where I like it")
        app.deliver("thanks")
        await pilot.pause(0.1)
        chat = " ".join(str(w.source) for w in app.query("#messages Markdown"))
        assert sent == [] and "isn't running yet" in chat, chat
        app.post_message(ServiceChange(LiveService("model", "x"), True))
        await pilot.pause(0.1)
        assert sent == []
        app.post_message(ServiceChange(LiveService("assistant", "a"), True))
        await pilot.pause(0.1)
        assert sent == ["put the red block where I like it", "thanks"] and app.outbox == []
        app.deliver("what do you see?")
        assert sent[-1] == "what do you see?"
        app.post_message(ServiceChange(LiveService("assistant", "a"), False))
        await pilot.pause(0.1)
        app.deliver("hello?")
        assert sent[-1] == "what do you see?" and app.outbox == ["hello?"]
