"""The process graph: which services `tabletalk up` starts, in order. One list, used by the
supervisor, by `doctor` (what is expected) and checked against compose.yaml by the tests.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass


@dataclass(frozen=True)
class ServiceSpec:
    """One child process: its role on the bus and the `tabletalk` arguments that start it."""

    role: str
    args: tuple[str, ...]

    def argv(self) -> list[str]:
        return [sys.executable, "-m", "tabletalk", *self.args]


ROUTER = ServiceSpec("router", ("router",))
SIM = ServiceSpec("sim", ("sim", "--robot", "sim"))
MODEL = ServiceSpec("model", ("model",))
PROFILES = ServiceSpec("profiles", ("profiles",))  # database: platformdirs user data folder
ASSISTANT = ServiceSpec("assistant", ("assistant",))
SERVICES: tuple[ServiceSpec, ...] = (SIM, MODEL, PROFILES, ASSISTANT)


def graph() -> tuple[ServiceSpec, ...]:
    """Router first: every other service connects to it."""
    return (ROUTER, *SERVICES)


def expected_roles() -> list[str]:
    return [spec.role for spec in graph()]
