"""Waiting out a service that is down: a request to the sim, the model host or the profiles
service that finds nothing answering says so once in the chat, waits for the service's
liveliness token and tries again, until it is back, the wait runs out or the person cancels.
The conversation (scene reads) and the executor (every step) both wait this way. A turn that
moves a robot waits, too, while another turn has that robot (RobotTurns)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TypeVar

from bus.model_client import MODEL_SERVICE
from bus.profiles_client import PROFILES_SERVICE
from bus.rpc import ServiceUnavailable
from bus.sim_client import SIM_SERVICE
from tasks.episode import CANCELLED

RESUME_WAIT_S = 120.0  # how long a paused episode waits for a service to come back
WAIT_POLL_S = 1.0
T = TypeVar("T")

Emit = Callable[..., None]  # emit(kind, **event fields)
WaitFor = Callable[[str, float], bool]  # wait_for(role, timeout_s) -> alive again?
PARTS = {"model": MODEL_SERVICE, "sim": SIM_SERVICE, "profiles": PROFILES_SERVICE}  # role: name


class Stopped(Exception):
    """The episode cannot go on: a service stayed down, or the person cancelled."""


def call_waiting(
    role: str, job: Callable[[], T], emit: Emit, cancel: threading.Event, wait_for: WaitFor
) -> T:
    """Run a request; while its service is down, say so once and wait for its liveliness
    token (then try again), up to RESUME_WAIT_S. Raises Stopped when it stays down or the
    person cancels."""
    try:
        return job()
    except ServiceUnavailable as error:
        emit(
            "status",
            text=f"The {PARTS[role]} is not answering ({error}). I'll carry on when it's back.",
        )
    waited = 0.0
    while not cancel.is_set():
        if waited >= RESUME_WAIT_S:
            raise Stopped(f"the {PARTS[role]} is unavailable")
        if not wait_for(role, WAIT_POLL_S):
            waited += WAIT_POLL_S
            continue
        try:
            result = job()
        except ServiceUnavailable:
            waited += WAIT_POLL_S
            cancel.wait(WAIT_POLL_S)  # alive but not answering yet: still loading
            continue
        emit("status", text=f"The {PARTS[role]} is back; carrying on.")
        return result
    raise Stopped(CANCELLED)


class RobotTurns:
    """One job at a time per robot: a turn that moves a robot holds it from the scene it
    plans on to the end of its run, so two people's episodes never interleave on one table
    (issue 15: 8 users at once, 3 of 8 instructions done, "already holding <obj_2>" from
    another user's pick). Others wait their turn, saying so, and can be cancelled."""

    def __init__(self) -> None:
        self._locks: dict[str, threading.Lock] = {}
        self._guard = threading.Lock()

    def hold(self, robot: str, emit: Emit, cancel: threading.Event) -> Callable[[], None]:
        """Wait until ``robot`` is free and take it; returns the release. Raises Stopped when
        the person cancels while waiting."""
        with self._guard:
            lock = self._locks.setdefault(robot, threading.Lock())
        if not lock.acquire(blocking=False):
            emit("status", text=f"Waiting for the robot ({robot}): another turn is running …")
            while not lock.acquire(timeout=WAIT_POLL_S):
                if cancel.is_set():
                    raise Stopped("cancelled while waiting for the robot")
        return lock.release
