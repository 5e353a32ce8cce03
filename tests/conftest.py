"""Fixtures that start real processes (a Zenoh router, services) and always tear them down."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from bus.liveliness import list_alive
from bus.session import ROUTER_ENV, BusConfig, open_session
from tabletalk.local_graph import free_endpoint

REPO = Path(__file__).resolve().parent.parent
os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering on the CPU (Mesa)
READY_TIMEOUT_S = 20.0


def free_port() -> int:
    return int(free_endpoint().rsplit(":", 1)[1])


def wait_listening(port: int, timeout_s: float = READY_TIMEOUT_S) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)
    raise TimeoutError(f"nothing listens on 127.0.0.1:{port} after {timeout_s} s")


def wait_until(predicate, timeout_s: float, interval_s: float = 0.05) -> float:
    """Poll until ``predicate()`` is true; return the seconds it took, or fail the test."""
    start = time.monotonic()
    while time.monotonic() - start < timeout_s:
        if predicate():
            return time.monotonic() - start
        time.sleep(interval_s)
    pytest.fail(f"condition not met within {timeout_s} s")


class Processes:
    """Starts `tabletalk …` (or any argv) as real child processes; kills them all at the end."""

    def __init__(self, env: dict[str, str]) -> None:
        self.env = env
        self.started: list[subprocess.Popen[bytes]] = []

    def tabletalk(self, *args: str, **kwargs) -> subprocess.Popen[bytes]:
        return self.start([sys.executable, "-m", "tabletalk", *args], **kwargs)

    def start(self, argv: list[str], env: dict[str, str] | None = None, **kwargs):
        kwargs.setdefault("stdout", subprocess.PIPE)
        kwargs.setdefault("stderr", subprocess.STDOUT)
        process = subprocess.Popen(
            argv, env={**self.env, **(env or {})}, start_new_session=True, cwd=REPO, **kwargs
        )
        self.started.append(process)
        return process

    def run(self, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "tabletalk", *args],
            env=self.env,
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=timeout,
        )

    def close(self) -> None:
        for process in self.started:
            if process.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=5)
            if process.stdout:
                process.stdout.close()


@pytest.fixture
def endpoint() -> str:
    return free_endpoint()


@pytest.fixture
def procs(endpoint: str, tmp_path: Path) -> Iterator[Processes]:
    # a profiles service started by a test (e.g. under `tabletalk up`) writes here, never
    # to the person's real database
    env = {**os.environ, ROUTER_ENV: endpoint, "PYTHONUNBUFFERED": "1",
           "TABLETALK_PROFILES_DB": str(tmp_path / "profiles.db")}  # fmt: skip
    env.pop("TABLETALK_PARENT_PID", None)
    processes = Processes(env)
    yield processes
    processes.close()


@pytest.fixture
def router(procs: Processes, endpoint: str) -> str:
    """A real Zenoh router in its own process, on a free loopback port."""
    procs.tabletalk("router")
    wait_listening(int(endpoint.rsplit(":", 1)[1]))
    with open_session(BusConfig(router=endpoint)) as s:
        wait_until(lambda: any(live.role == "router" for live in list_alive(s)), READY_TIMEOUT_S)
    return endpoint


@pytest.fixture
def session(router: str) -> Iterator[zenoh.Session]:
    with open_session(BusConfig(router=router)) as s:
        yield s
