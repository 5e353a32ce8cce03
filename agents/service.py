"""`tabletalk assistant`: one conversation per user over ``tt/assistant/<user>/in`` → ``/events``.

The Zenoh callback only queues samples; a dispatcher thread decodes them and hands each to
its user's worker thread, so one person's long episode never delays another's turn. A
"stop" is seen by the dispatcher at once and cancels the running episode between steps.
A payload that does not decode gets an ``error`` event (when the key names a user) and the
service keeps serving. Liveliness tells a paused episode when the model host or the sim is
back.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
import uuid
from dataclasses import dataclass

import zenoh

from agents.conversation import Conversation
from agents.intents import classify
from agents.understanding.reader import Reader
from bus import keys
from bus.assistant_messages import AssistantEvent, ChatMessage
from bus.liveliness import LiveService, watch_alive
from bus.node import ServiceNode
from bus.schema import DecodeFailure, decode_request, encode
from bus.session import BusConfig

log = logging.getLogger(__name__)
ROLE = "assistant"
INBOX_DEPTH = 1024
MAX_MESSAGE_CHARS = 4000  # longer messages are refused with a clear error
STARTUP_WAIT_S = 60.0  # a turn waits this long (from our start) for services not up yet
STARTUP_ROLES = ("sim", "model", "profiles")  # what a turn uses


@dataclass(frozen=True)
class AssistantConfig:
    """Nothing to configure yet beyond the bus; kept so `main(config, …)` has one shape."""

    max_message_chars: int = MAX_MESSAGE_CHARS


class Presence:
    """Which roles are alive right now, from liveliness; ``wait_for`` blocks until one is."""

    def __init__(self) -> None:
        self._alive: dict[str, set[str]] = {}
        self._seen: set[str] = set()  # roles alive at some point since we started
        self._changed = threading.Condition()
        self.started = time.monotonic()

    def update(self, service: LiveService, alive: bool) -> None:
        with self._changed:
            ids = self._alive.setdefault(service.role, set())
            (ids.add if alive else ids.discard)(service.id)
            if alive:
                self._seen.add(service.role)
            self._changed.notify_all()

    def starting(self) -> tuple[list[str], float]:
        """The roles a turn uses that have not come up yet while the stack is starting
        (within STARTUP_WAIT_S of our start), and how long is left to wait for them. A
        service that went away later is not "starting": the turn says so instead."""
        left = STARTUP_WAIT_S - (time.monotonic() - self.started)
        with self._changed:
            missing = [r for r in STARTUP_ROLES if r not in self._seen]
        return (missing, left) if left > 0 else ([], 0.0)

    def alive(self, role: str) -> bool:
        with self._changed:
            return bool(self._alive.get(role))

    def wait_for(self, role: str, timeout_s: float) -> bool:
        with self._changed:
            return self._changed.wait_for(lambda: bool(self._alive.get(role)), timeout_s)


class UserWorker:
    """A user's turns, one at a time, in arrival order."""

    def __init__(self, conversation: Conversation) -> None:
        self.conversation = conversation
        self.inbox: queue.Queue[ChatMessage | None] = queue.Queue()
        self.busy = threading.Event()
        self.thread = threading.Thread(
            target=self._loop, name=f"user-{conversation.user}", daemon=True
        )
        self.thread.start()

    def _loop(self) -> None:
        while (message := self.inbox.get()) is not None:
            self.busy.set()
            try:
                self.conversation.handle(message)
            finally:
                self.busy.clear()

    def stop(self) -> None:
        self.conversation.cancel.set()
        self.inbox.put(None)
        self.thread.join(timeout=5.0)


def main(bus: BusConfig, config: AssistantConfig) -> None:
    reader = Reader()  # the understanding model and its encoder, loaded before serving
    with ServiceNode(ROLE, bus) as node:
        session = node.session
        presence = Presence()
        workers: dict[str, UserWorker] = {}

        def publish(event: AssistantEvent) -> None:
            session.put(
                keys.assistant(event.user, "events"),
                encode(event),
                encoding=zenoh.Encoding(event.encoding()),
            )

        def refuse(user: str, error: str) -> None:
            log.warning("refused a message for %s: %s", user, error)
            publish(
                AssistantEvent(
                    user=user, message_id="", seq=0, kind="error", at=time.time(), text=error
                )
            )

        def route(sample: zenoh.Sample) -> None:
            try:
                user, _ = keys.parse_assistant(str(sample.key_expr))
            except ValueError as bad:
                log.warning("ignored a message on %s: %s", sample.key_expr, bad)
                return
            try:
                message = decode_request(
                    sample.payload.to_bytes(), ChatMessage, str(sample.encoding)
                )
            except DecodeFailure as failure:
                refuse(user, f"the assistant cannot read that message: {failure}")
                return
            if len(message.text) > config.max_message_chars:
                refuse(
                    user,
                    f"message too long: {len(message.text)} characters (at most "
                    f"{config.max_message_chars})",
                )
                return
            if not message.message_id:
                message = ChatMessage(
                    text=message.text,
                    message_id=uuid.uuid4().hex[:12],
                    robot=message.robot,
                    sent_at=message.sent_at,
                )
            try:
                keys.sim(message.robot, "state")
            except ValueError as bad:
                refuse(user, f"bad robot id: {bad}")
                return
            worker = workers.get(user)
            if worker is None:
                worker = workers[user] = UserWorker(
                    Conversation(
                        user, session, publish, presence.wait_for, presence.starting, reader
                    )
                )
            # a "stop" during a job is seen here, at once, by the rules' fast check; the
            # turn itself is read once, by the worker
            if worker.busy.is_set() and classify(message.text) == "cancel":
                worker.conversation.cancel.set()
            worker.inbox.put(message)

        inbox = session.declare_subscriber(
            keys.assistant_all("in"), zenoh.handlers.FifoChannel(INBOX_DEPTH)
        )

        def dispatch() -> None:
            for sample in inbox:
                try:
                    route(sample)
                except Exception:  # one bad message must not stop the dispatcher
                    log.exception("dispatching a message failed")

        with watch_alive(session, presence.update):
            thread = threading.Thread(target=dispatch, name="assistant-dispatch", daemon=True)
            thread.start()
            node.wait()
            inbox.undeclare()
            for worker in workers.values():
                worker.stop()
