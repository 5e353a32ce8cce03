"""The client side of a conversation with the assistant: send a message, read its events.

Used by `tabletalk ask`, the end-to-end bench and the TUI (which talks to the assistant only
over the bus). Events arrive on a Zenoh subscriber and are handed to a queue by a thread of
ours, so a caller can wait with a timeout.
"""

from __future__ import annotations

import queue
import threading
import time
import uuid
from collections.abc import Callable

import zenoh

from bus import keys
from bus.assistant_messages import DEFAULT_ROBOT, AssistantEvent, ChatMessage, TurnSummary
from bus.liveliness import LiveService, watch_alive
from bus.schema import DecodeFailure, decode, encode

ASSISTANT_ROLE = "assistant"
DEFAULT_TURN_TIMEOUT_S = 300.0
EVENT_DEPTH = 4096
ALIVE_WAIT_S = 2.0  # how long assistant_alive waits for the watch's first report
TAKEN_UP_S = 30.0  # a turn none of whose events came by then was lost on the way
NOT_TAKEN_UP = (
    "the assistant did not take up the message within {s:g} s (it or the router was "
    "restarting as it was sent, so it was lost); say it again"
)
ASSISTANT_LEFT = (
    "the assistant went away during this turn (it is restarting, or the router is), so the "
    "turn is lost; say it again once `tabletalk doctor` shows the assistant back"
)


class AssistantUnavailable(RuntimeError):
    """No assistant is alive, or a turn did not finish in time."""


class ChatClient:
    """One user's side of the conversation. Use in a ``with`` block."""

    def __init__(self, session: zenoh.Session, user: str, robot: str = DEFAULT_ROBOT) -> None:
        self.session = session
        self.user = user
        self.robot = robot
        self.in_key = keys.assistant(user, "in")
        self.events: queue.Queue[AssistantEvent] = queue.Queue()
        self._subscriber = session.declare_subscriber(
            keys.assistant(user, "events"), zenoh.handlers.FifoChannel(EVENT_DEPTH)
        )
        self._thread = threading.Thread(target=self._pump, name=f"chat-{user}", daemon=True)
        self._thread.start()
        self._assistant_left = threading.Event()  # set when an assistant's token goes
        self._assistants: set[str] = set()  # the assistants alive now, from the watch
        self._changed = threading.Condition()
        self._watch = watch_alive(session, self._on_alive)

    def _on_alive(self, service: LiveService, alive: bool) -> None:
        if service.role != ASSISTANT_ROLE:
            return
        with self._changed:
            if alive:
                self._assistants.add(service.id)
            else:
                self._assistants.discard(service.id)
                self._assistant_left.set()
            self._changed.notify_all()

    def _pump(self) -> None:
        for sample in self._subscriber:
            try:
                self.events.put(
                    decode(sample.payload.to_bytes(), AssistantEvent, str(sample.encoding))
                )
            except DecodeFailure:
                continue  # not ours to fix: the assistant's own events always decode

    def assistant_alive(self, wait_s: float = ALIVE_WAIT_S) -> bool:
        """Whether an assistant holds its liveliness token (the watch's history reports the
        ones alive when it started; a second liveliness query right after it could miss
        them)."""
        with self._changed:
            return self._changed.wait_for(lambda: bool(self._assistants), wait_s)

    def send(self, text: str, cancels: str = "") -> str:
        """Publish one message (or, with ``cancels``, the cancel of that turn); returns its
        message id."""
        message = ChatMessage(
            text=text, message_id=uuid.uuid4().hex[:12], robot=self.robot, sent_at=time.time(),
            cancels=cancels,
        )  # fmt: skip
        payload = encode(message)
        if len(payload) > ChatMessage.MAX_BYTES:
            raise ValueError(
                f"message of {len(text)} characters is too long to send "
                f"(at most {ChatMessage.MAX_BYTES} bytes on the wire)"
            )
        self.session.put(self.in_key, payload, encoding=zenoh.Encoding(message.encoding()))
        return message.message_id

    def cancel(self, message_id: str) -> None:
        """Ask the assistant to stop the turn ``message_id`` (or drop it, if still queued)."""
        self.send("", cancels=message_id)

    def ask(
        self,
        text: str,
        timeout_s: float = DEFAULT_TURN_TIMEOUT_S,
        on_event: Callable[[AssistantEvent], None] | None = None,
    ) -> TurnSummary:
        """One turn: send ``text`` and wait for its ``done`` event. Only events that carry
        this turn's message id count; past ``timeout_s`` the turn is cancelled too, so
        giving up here also stops the robot."""
        if not timeout_s > 0:
            raise ValueError(f"bad timeout {timeout_s!r}: must be > 0 seconds")
        self._assistant_left.clear()
        message_id = self.send(text)
        sent = time.monotonic()
        deadline = sent + timeout_s
        heard = False  # any event of this turn yet
        while True:
            if self._assistant_left.is_set():  # it died, or the router did: nothing will come
                raise AssistantUnavailable(ASSISTANT_LEFT)
            if not heard and time.monotonic() - sent > min(TAKEN_UP_S, timeout_s):
                raise AssistantUnavailable(NOT_TAKEN_UP.format(s=min(TAKEN_UP_S, timeout_s)))
            left = deadline - time.monotonic()
            if left <= 0:
                self.cancel(message_id)
                raise AssistantUnavailable(
                    f"the assistant did not finish the turn within {timeout_s:g} s; "
                    "asked it to stop the turn"
                )
            try:
                event = self.events.get(timeout=min(left, 1.0))
            except queue.Empty:
                continue
            if event.message_id != message_id:
                continue
            heard = True
            if on_event is not None:
                on_event(event)
            if event.kind == "error" and event.seq == 0:
                raise AssistantUnavailable(event.text)  # refused before it became a turn
            if event.kind == "done" and event.summary is not None:
                return event.summary

    def close(self) -> None:
        self._watch.close()
        self._subscriber.undeclare()
        self._thread.join(timeout=2.0)

    def __enter__(self) -> ChatClient:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
