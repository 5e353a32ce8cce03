"""A user's worker: turns one at a time in arrival order, a queued turn its sender cancelled
is dropped with a reply, and an idle worker's thread ends (issue 15: 300 distinct user names
left 300 threads behind for good)."""

from __future__ import annotations

import threading
import time

from agents.service import UserWorker
from bus.assistant_messages import ChatMessage


class Recording:
    """Stands in for the Conversation, whose turns need the whole stack: records what the
    worker asks of it, and the first turn waits until released."""

    def __init__(self) -> None:
        self.user = "ann"
        self.cancel = threading.Event()
        self.handled: list[str] = []
        self.dropped: list[str] = []
        self.release = threading.Event()

    def begin(self) -> None:
        self.cancel.clear()

    def handle(self, message: ChatMessage) -> None:
        if not self.handled:
            self.release.wait(5)
        self.handled.append(message.message_id)

    def cancelled_before_start(self, message: ChatMessage) -> None:
        self.dropped.append(message.message_id)


def _message(i: str) -> ChatMessage:
    return ChatMessage(text=f"turn {i}", message_id=i)


def _worker_threads() -> int:
    return sum(t.name == "user-ann" for t in threading.enumerate())


def _wait(predicate, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "condition not met in time"
        time.sleep(0.01)


def test_turns_run_in_order_a_cancelled_queued_one_is_dropped_and_idle_threads_end():
    conversation = Recording()
    worker = UserWorker(conversation, idle_s=0.2)  # type: ignore[arg-type]
    for i in ("a", "b", "c"):
        worker.put(_message(i))
    _wait(worker.busy.is_set)
    worker.cancel("b")  # queued behind a: dropped when its turn comes
    worker.cancel("a")  # running: its cancel is set
    assert conversation.cancel.is_set()
    conversation.release.set()
    _wait(lambda: conversation.handled == ["a", "c"] and conversation.dropped == ["b"])
    _wait(lambda: worker.thread is None and _worker_threads() == 0)
    worker.put(_message("d"))  # a new message starts a new thread
    _wait(lambda: conversation.handled == ["a", "c", "d"])
    _wait(lambda: _worker_threads() == 0)
