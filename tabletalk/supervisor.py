"""`tabletalk up`: start the router and every service as child processes and keep them up.

Children are started with subprocess (never fork: they hold Zenoh sessions), each in its own
session so a terminal Ctrl-C reaches only the supervisor, which then stops them in order. A
child that dies is restarted with exponential backoff; one that keeps crashing is said so,
loudly, and retried slowly from then on (never given up for good: what made it crash, a port
taken or a disk full, may pass). Each child learns our pid and stops itself if we vanish
(bus.node.watch_parent).
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

from bus import certs, credentials
from bus.node import PARENT_PID_ENV, SERVICE_ID_ENV, install_stop_signals
from bus.session import ROUTER_ENV, BusConfig
from tabletalk.services import ServiceSpec

POLL_S = 0.1
BACKOFF_S = (0.5, 1.0, 2.0, 4.0, 8.0)
HEALTHY_AFTER_S = 10.0  # a child up this long was not crash-looping: its backoff is reset (a
# kill -9 of a running service is restarted after the first step, not an escalated one)
MAX_CRASHES = 5
CRASH_WINDOW_S = 60.0
SLOW_RETRY_S = 30.0  # the retry period of a child that died MAX_CRASHES times in the window
STOP_GRACE_S = 3.0  # SIGTERM, then SIGKILL: everything is gone within 5 s
ROUTER_READY_TIMEOUT_S = 10.0
NAME_WIDTH = 9


def deployment_credentials(router: str, person: str | None = None) -> Path | None:
    """`up` makes the deployment's credentials on first start (``TABLETALK_AUTH``'s folder,
    else bus.credentials.default_folder) and the person at the app one of their own; None
    with ``TABLETALK_AUTH=off`` (every client admitted, as before credentials)."""
    if os.environ.get(credentials.AUTH_ENV) == "off":
        return None
    folder = credentials.folder_from_env() or credentials.default_folder()
    credentials.ensure(folder, router)
    if person:
        credentials.add_person(folder, person)
    os.environ[credentials.AUTH_ENV] = str(folder)  # this process (the app) and its children
    return folder


def service_id() -> str:
    """A stable id for this machine's services, so a restarted child keeps its name."""
    host = "".join(c if c.isalnum() or c in "-_" else "-" for c in socket.gethostname())
    return host or "local"


@dataclass
class Child:
    spec: ServiceSpec
    process: subprocess.Popen[bytes] | None = None
    started_at: float = 0.0
    restart_at: float | None = None
    crashes: deque[float] = field(default_factory=deque)
    failures_in_row: int = 0

    @property
    def name(self) -> str:
        return self.spec.name


class Supervisor:
    def __init__(
        self, config: BusConfig, specs: tuple[ServiceSpec, ...], out=sys.stdout,
        slow_retry_s: float = SLOW_RETRY_S, auth: Path | None = None,
    ) -> None:  # fmt: skip
        self.config = config
        self.auth = auth  # the credentials folder every child joins with (None: no auth)
        self.slow_retry_s = slow_retry_s
        self.children = [Child(spec) for spec in specs]
        self.stop = threading.Event()
        self.out = out
        self._print_lock = threading.Lock()

    # logging -------------------------------------------------------------------------------
    def say(self, name: str, line: str) -> None:
        with self._print_lock:
            self.out.write(f"{name:>{NAME_WIDTH}} | {line}\n")
            self.out.flush()

    def _pump(self, child: Child, process: subprocess.Popen[bytes]) -> None:
        assert process.stdout is not None
        for raw in process.stdout:
            self.say(child.name, raw.decode("utf-8", errors="replace").rstrip())

    # children ------------------------------------------------------------------------------
    def _env(self, child: Child) -> dict[str, str]:
        env = dict(os.environ)
        env[ROUTER_ENV] = self.config.router
        if self.auth is not None:  # each child joins as its role
            env[credentials.AUTH_ENV] = str(self.auth)
            env[credentials.IDENTITY_ENV] = child.spec.role
        env[PARENT_PID_ENV] = str(os.getpid())
        env[SERVICE_ID_ENV] = service_id()
        env["PYTHONUNBUFFERED"] = "1"
        return env

    def _start(self, child: Child) -> None:
        process = subprocess.Popen(
            child.spec.argv(),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=self._env(child),
            start_new_session=True,
        )
        child.process, child.started_at, child.restart_at = process, time.monotonic(), None
        threading.Thread(target=self._pump, args=(child, process), daemon=True).start()
        self.say("up", f"started {child.name} (pid {process.pid})")

    def _on_exit(self, child: Child, code: int) -> None:
        now = time.monotonic()
        if now - child.started_at > HEALTHY_AFTER_S:
            child.failures_in_row = 0
        child.crashes.append(now)
        while child.crashes and now - child.crashes[0] > CRASH_WINDOW_S:
            child.crashes.popleft()
        child.process = None
        if len(child.crashes) >= MAX_CRASHES:
            self.say(
                "up",
                f"!!! {child.name} KEEPS CRASHING: it died {len(child.crashes)} times in "
                f"{CRASH_WINDOW_S:.0f} s (last exit code {code}); retrying every "
                f"{self.slow_retry_s:g} s, the rest keeps running",
            )
            child.crashes.clear()
            child.restart_at = now + self.slow_retry_s
            return
        delay = BACKOFF_S[min(child.failures_in_row, len(BACKOFF_S) - 1)]
        child.failures_in_row += 1
        child.restart_at = now + delay
        self.say("up", f"{child.name} exited with code {code}; restarting in {delay:g} s")

    def _wait_router(self) -> None:
        host, port = _host_port(self.config.router)
        deadline = time.monotonic() + ROUTER_READY_TIMEOUT_S
        while time.monotonic() < deadline and not self.stop.is_set():
            try:
                with socket.create_connection((host, port), timeout=0.2):
                    return
            except OSError:
                time.sleep(0.05)
        self.say("up", f"router not listening on {self.config.router} yet; starting the rest")

    # main loop -----------------------------------------------------------------------------
    def run(self) -> int:
        """Run until SIGINT/SIGTERM; returns the exit code."""
        install_stop_signals(self.stop)
        self.say("up", f"bus at {self.config.router}; Ctrl-C stops everything")
        for index, child in enumerate(self.children):
            self._start(child)
            if index == 0 and child.spec.role == "router":
                self._wait_router()
        try:
            while not self.stop.wait(POLL_S):
                self._tend()
        finally:
            self.shutdown()
        return 0

    def _tend(self) -> None:
        now = time.monotonic()
        for child in self.children:
            if child.process is not None:
                code = child.process.poll()
                if code is not None:
                    self._on_exit(child, code)
            elif child.restart_at is not None and now >= child.restart_at:
                self._start(child)

    def shutdown(self) -> None:
        """SIGTERM every child (services before the router), SIGKILL what is left."""
        self.stop.set()
        running = [c.process for c in reversed(self.children) if c.process is not None]
        for process in running:
            _signal(process, signal.SIGTERM)
        deadline = time.monotonic() + STOP_GRACE_S
        for process in running:
            try:
                process.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _signal(process, signal.SIGKILL)
                process.wait(timeout=1.0)
        self.say("up", "all services stopped")


def _signal(process: subprocess.Popen[bytes], signum: int) -> None:
    """Signal the child's whole process group, so its own children go too."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signum)


def _host_port(endpoint: str) -> tuple[str, int]:
    return certs.endpoint_host(endpoint), int(endpoint.rpartition(":")[2])


def main(config: BusConfig, specs: tuple[ServiceSpec, ...], auth: Path | None = None) -> int:
    return Supervisor(config, specs, auth=auth).run()
