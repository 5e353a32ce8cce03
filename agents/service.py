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

import msgspec
import zenoh

from agents.conversation import Conversation
from agents.intents import classify
from agents.understanding.reader import Reader
from agents.waiting import RobotTurns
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
IDLE_THREAD_S = 60.0  # a user's worker thread ends after this long with nothing to do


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
    """A user's turns, one at a time, in arrival order. Its thread runs only while there is
    something to do: idle for IDLE_THREAD_S, it ends (a new message starts another), so a
    stream of distinct user names does not leave a thread each behind."""

    def __init__(self, conversation: Conversation, idle_s: float = IDLE_THREAD_S) -> None:
        self.conversation = conversation
        self.idle_s = idle_s
        self.inbox: queue.Queue[ChatMessage | None] = queue.Queue()
        self.busy = threading.Event()
        self.current = ""  # the message id of the turn running now
        self.cancelled: set[str] = set()  # queued turns to drop when their turn comes
        self._lock = threading.Lock()
        self.thread: threading.Thread | None = None

    def put(self, message: ChatMessage) -> None:
        with self._lock:
            self.inbox.put(message)
            if self.thread is None:
                name = f"user-{self.conversation.user}"
                self.thread = threading.Thread(target=self._loop, name=name, daemon=True)
                self.thread.start()

    def cancel(self, message_id: str) -> None:
        """Stop the turn ``message_id``: between steps if it runs, before it starts if queued."""
        with self._lock:
            if self.busy.is_set() and self.current == message_id:
                self.conversation.cancel.set()
            else:
                self.cancelled.add(message_id)

    def _next(self) -> ChatMessage | None:
        """The next message, or None once idle for ``idle_s`` (the thread then ends; a put
        under the lock either lands before this check or starts a new thread)."""
        while True:
            try:
                return self.inbox.get(timeout=self.idle_s)
            except queue.Empty:
                with self._lock:
                    if self.inbox.empty():
                        self.thread = None
                        return None

    def _loop(self) -> None:
        while (message := self._next()) is not None:
            with self._lock:
                dropped = message.message_id in self.cancelled
                self.cancelled.discard(message.message_id)
                self.current = message.message_id
                if not dropped:
                    self.conversation.begin()
                    self.busy.set()
            try:
                if dropped:
                    self.conversation.cancelled_before_start(message)
                else:
                    self.conversation.handle(message)
            finally:
                self.busy.clear()

    def stop(self) -> None:
        self.conversation.cancel.set()
        with self._lock:
            thread, self.thread = self.thread, None
            self.inbox.put(None)
        if thread is not None:
            thread.join(timeout=5.0)


def said_message_id(payload: bytes) -> str:
    """The message id in a payload that did not decode as a ChatMessage, where it has one
    (so the refusal reaches the turn that sent it); "" where it cannot be read."""
    if len(payload) > ChatMessage.MAX_BYTES:
        return ""
    try:
        document = msgspec.json.decode(payload)
    except (msgspec.DecodeError, RecursionError):
        return ""
    said = document.get("message_id") if isinstance(document, dict) else None
    return said if isinstance(said, str) else ""


def main(bus: BusConfig, config: AssistantConfig) -> None:
    reader = Reader()  # the understanding model and its encoder, loaded before serving
    with ServiceNode(ROLE, bus) as node:
        session = node.session
        presence = Presence()
        workers: dict[str, UserWorker] = {}
        robots = RobotTurns()  # one job at a time per robot, across every user

        def publish(event: AssistantEvent) -> None:
            session.put(
                keys.assistant(event.user, "events"),
                encode(event),
                encoding=zenoh.Encoding(event.encoding()),
            )

        def refuse(user: str, error: str, message_id: str) -> None:
            log.warning("refused a message for %s: %s", user, error)
            publish(
                AssistantEvent(
                    user=user, message_id=message_id, seq=0, kind="error", at=time.time(),
                    text=error,
                )
            )  # fmt: skip

        def route(sample: zenoh.Sample) -> None:
            try:
                user, _ = keys.parse_assistant(str(sample.key_expr))
            except ValueError as bad:
                log.warning("ignored a message on %s: %s", sample.key_expr, bad)
                return
            payload = sample.payload.to_bytes()
            try:
                message = decode_request(payload, ChatMessage, str(sample.encoding))
            except DecodeFailure as failure:
                said = said_message_id(payload)
                refuse(user, f"the assistant cannot read that message: {failure}", said)
                return
            if len(message.text) > config.max_message_chars:
                refuse(
                    user,
                    f"message too long: {len(message.text)} characters (at most "
                    f"{config.max_message_chars})",
                    message.message_id,
                )
                return
            try:
                keys.sim(message.robot, "state")
            except ValueError as bad:
                refuse(user, f"bad robot id: {bad}", message.message_id)
                return
            worker = workers.get(user)
            if worker is None:
                worker = workers[user] = UserWorker(
                    Conversation(
                        user,
                        session,
                        publish,
                        presence.wait_for,
                        presence.starting,
                        reader,
                        robots,
                    )
                )
            if message.cancels:
                worker.cancel(message.cancels)
                return
            # the assistant's clock, not the client's, dates what was said; every turn has
            # an id its events carry
            message = msgspec.structs.replace(
                message, message_id=message.message_id or uuid.uuid4().hex[:12],
                sent_at=time.time(),
            )  # fmt: skip
            # a "stop" during a job is seen here, at once, by the rules' fast check; the
            # turn itself is read once, by the worker
            if worker.busy.is_set() and classify(message.text) == "cancel":
                worker.conversation.cancel.set()
            worker.put(message)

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
