"""Linux network namespaces standing for hosts in the multi-host tests (test_hosts,
test_sites): made by the test, each with its loopback up, and removed when it ends (a
namespace's links go with it). Needs root; elsewhere the test is skipped with the reason."""

from __future__ import annotations

import os
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import pytest


def run(*argv: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(argv, capture_output=True, text=True, check=check, timeout=30)


def cannot_make_namespaces() -> str | None:
    """Why this machine cannot make network namespaces, or None."""
    if os.geteuid() != 0:
        return "needs root to make network namespaces"
    probe = f"tt-probe-{os.getpid()}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f"`ip netns add` failed: {made.stderr.strip()}"
    run("ip", "netns", "del", probe, check=False)
    return None


@dataclass(frozen=True)
class Namespaces:
    """The namespaces' names (``prefix-host``) and how to run a command in one."""

    prefix: str

    def ns(self, host: str) -> str:
        return f"{self.prefix}-{host}"

    def exec(self, host: str, *argv: str) -> list[str]:
        return ["ip", "netns", "exec", self.ns(host), *argv]


@contextmanager
def made(prefix: str, hosts: tuple[str, ...]) -> Iterator[Namespaces]:
    """One namespace per host, loopback up, all removed at the end; skips the test where
    namespaces cannot be made."""
    reason = cannot_make_namespaces()
    if reason is not None:
        pytest.skip(reason)
    names = Namespaces(f"{prefix}{os.getpid() % 100000}")
    done: list[str] = []
    try:
        for host in hosts:
            run("ip", "netns", "add", names.ns(host))
            done.append(names.ns(host))
            run(*names.exec(host, "ip", "link", "set", "lo", "up"))
        yield names
    finally:
        for ns in done:
            run("ip", "netns", "del", ns, check=False)
