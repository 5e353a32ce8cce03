"""What every service process shares: a session, a liveliness token, an info queryable, and a
clean way to run until told to stop (SIGINT/SIGTERM, or the supervisor that started it dying).
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
import uuid
from contextlib import ExitStack
from importlib import metadata

import zenoh

from bus import keys
from bus.liveliness import declare_alive
from bus.messages import Ping, ServiceInfo
from bus.rpc import serve
from bus.session import BusConfig, RouterUnreachable, open_session

PARENT_PID_ENV = "TABLETALK_PARENT_PID"
SERVICE_ID_ENV = "TABLETALK_SERVICE_ID"
PARENT_POLL_S = 0.5
OPEN_RETRY_S = (0.2, 0.5, 1.0, 2.0)
OPEN_WARN_AFTER = 3  # quiet while the router is merely starting
log = logging.getLogger(__name__)


def package_version() -> str:
    try:
        return metadata.version("tabletalk")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def default_service_id() -> str:
    """From the supervisor's environment when set, so a restarted child keeps its id."""
    return os.environ.get(SERVICE_ID_ENV) or uuid.uuid4().hex[:8]


def open_session_retrying(config: BusConfig, stop: threading.Event) -> zenoh.Session | None:
    """Open a session, retrying while the router is not up yet; None when stopped first."""
    attempt = 0
    while not stop.is_set():
        try:
            return open_session(config)
        except RouterUnreachable as error:
            delay = OPEN_RETRY_S[min(attempt, len(OPEN_RETRY_S) - 1)]
            if attempt == OPEN_WARN_AFTER or (attempt and attempt % 20 == 0):
                log.warning("%s; retrying", error)
            attempt += 1
            stop.wait(delay)
    return None


class ServiceNode:
    """A service's presence on the bus. Use in a ``with`` block::

    with ServiceNode("sim", config) as node:
        serve(node.session, key, Request, handle, service=node.name)
        node.wait()
    """

    def __init__(
        self,
        role: str,
        config: BusConfig,
        service_id: str | None = None,
        details: dict[str, str] | None = None,
        session: zenoh.Session | None = None,
    ) -> None:
        self.role = role
        self.id = service_id or default_service_id()
        self.config = config
        self.details = dict(details or {})
        self.stop = threading.Event()
        self.started_at = time.time()
        self._given_session = session
        self._stack = ExitStack()
        self._announced = False
        self.session: zenoh.Session

    @property
    def name(self) -> str:
        return f"{self.role}/{self.id}"

    def __enter__(self) -> ServiceNode:
        install_stop_signals(self.stop)
        watch_parent(self.stop)
        session = self._given_session or open_session_retrying(self.config, self.stop)
        if session is None:
            raise SystemExit(0)
        if self._given_session is None:
            self._stack.enter_context(session)
        self.session = session
        self._stack.enter_context(
            serve(session, keys.info(self.role, self.id), Ping, self._info, service=self.name)
        )
        return self

    def announce(self) -> None:
        """Declare the liveliness token: call once every queryable is up (wait() does), so
        nobody sees the service alive before it can answer."""
        if self._announced:
            return
        self._announced = True
        self._stack.callback(declare_alive(self.session, self.role, self.id).undeclare)
        log.info("%s up (version %s, pid %d)", self.name, package_version(), os.getpid())

    def __exit__(self, *_exc: object) -> None:
        self.stop.set()
        self._stack.close()
        log.info("%s down", self.name)

    def _info(self, ping: Ping) -> ServiceInfo:
        return ServiceInfo(
            role=self.role,
            id=self.id,
            version=package_version(),
            pid=os.getpid(),
            started_at=self.started_at,
            seq=ping.seq,
            details=self.details,
        )

    def wait(self) -> None:
        """Announce the service, then block until a stop signal or the supervisor is gone."""
        self.announce()
        while not self.stop.wait(PARENT_POLL_S):
            pass


def install_stop_signals(stop: threading.Event) -> None:
    """SIGINT and SIGTERM set ``stop`` (only possible from the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())


def watch_parent(stop: threading.Event) -> None:
    """Set ``stop`` when the supervisor that started us dies, so no child is left orphaned."""
    parent = os.environ.get(PARENT_PID_ENV)
    if not parent or not parent.isdigit():
        return
    parent_pid = int(parent)

    def loop() -> None:
        while not stop.wait(PARENT_POLL_S):
            if os.getppid() != parent_pid:
                log.warning("supervisor %d is gone; stopping", parent_pid)
                stop.set()

    threading.Thread(target=loop, name="watch-parent", daemon=True).start()
