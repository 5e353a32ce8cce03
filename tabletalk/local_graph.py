"""A private graph for one command: a router on a free loopback port plus the services it
needs, started as child processes and torn down on exit. Used by `tabletalk eval` and the
benchmarks, so they need no running stack and disturb none.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from contextlib import ExitStack

import zenoh

from bus.credentials import AUTH_ENV
from bus.liveliness import LiveService, list_alive
from bus.node import open_session_retrying
from bus.session import ROUTER_ENV, BusConfig

READY_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 5.0


def free_endpoint() -> str:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{sock.getsockname()[1]}"


class LocalGraph:
    """``with LocalGraph([["sim", "--robot", "a"]], [LiveService("sim", "a")]) as g: g.session``"""

    def __init__(self, services: list[list[str]], expect: list[LiveService]) -> None:
        self.endpoint = free_endpoint()
        self.services = services
        self.expect = expect
        self.processes: list[subprocess.Popen[bytes]] = []
        self._stack = ExitStack()
        self.session: zenoh.Session

    def _start(self, args: list[str]) -> None:
        env = {**os.environ, ROUTER_ENV: self.endpoint, "PYTHONUNBUFFERED": "1",
               AUTH_ENV: "off"}  # a private graph on loopback admits its own processes  # fmt: skip
        env.pop("TABLETALK_PARENT_PID", None)
        self.processes.append(
            subprocess.Popen(
                [sys.executable, "-m", "tabletalk", *args],
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )

    def __enter__(self) -> LocalGraph:
        self._stack.callback(self._stop)
        try:
            self._start(["router"])
            for args in self.services:
                self._start(args)
            session = open_session_retrying(BusConfig(router=self.endpoint), threading.Event())
            assert session is not None
            self.session = self._stack.enter_context(session)
            self._wait_ready()
        except BaseException:
            self._stack.close()
            raise
        return self

    def _wait_ready(self) -> None:
        deadline = time.monotonic() + READY_TIMEOUT_S
        while True:
            missing = set(self.expect) - set(list_alive(self.session))
            if not missing:
                return
            dead = [p.args for p in self.processes if p.poll() is not None]
            if dead or time.monotonic() > deadline:
                raise RuntimeError(
                    f"private graph did not come up: missing {sorted(missing)}; exited: {dead}"
                )
            time.sleep(0.1)

    def _stop(self) -> None:
        for process in reversed(self.processes):
            process.terminate()
        for process in self.processes:
            try:
                process.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()

    def __exit__(self, *_exc: object) -> None:
        self._stack.close()
