"""Liveliness: every service holds a token ``tt/alive/<role>/<id>``; these helpers read them."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from bus import keys

LIST_TIMEOUT_S = 1.0


@dataclass(frozen=True, order=True)
class LiveService:
    role: str
    id: str


def declare_alive(session: zenoh.Session, role: str, service_id: str) -> zenoh.LivelinessToken:
    """Announce this service; the token vanishes when the session closes or the process dies."""
    return session.liveliness().declare_token(keys.alive(role, service_id))


def list_alive(session: zenoh.Session, timeout_s: float = LIST_TIMEOUT_S) -> list[LiveService]:
    """The services alive right now, sorted by role then id."""
    found: set[LiveService] = set()
    for reply in session.liveliness().get(keys.alive_all(), timeout=timeout_s):
        if reply.ok is not None:
            try:
                found.add(LiveService(*keys.parse_alive(str(reply.ok.key_expr))))
            except ValueError:
                continue
    return sorted(found)


@dataclass
class AliveWatch:
    """Calls ``on_change(service, alive)`` from its own thread as services come and go."""

    subscriber: zenoh.Subscriber
    thread: threading.Thread

    def close(self) -> None:
        self.subscriber.undeclare()
        self.thread.join(timeout=2.0)

    def __enter__(self) -> AliveWatch:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def watch_alive(
    session: zenoh.Session, on_change: Callable[[LiveService, bool], None]
) -> AliveWatch:
    """Watch liveliness; the services alive at the start are reported first (history)."""
    subscriber = session.liveliness().declare_subscriber(
        keys.alive_all(), zenoh.handlers.FifoChannel(256), history=True
    )

    def loop() -> None:
        for sample in subscriber:
            try:
                service = LiveService(*keys.parse_alive(str(sample.key_expr)))
            except ValueError:
                continue
            on_change(service, sample.kind == zenoh.SampleKind.PUT)

    thread = threading.Thread(target=loop, name="watch-alive", daemon=True)
    thread.start()
    return AliveWatch(subscriber, thread)
