"""The process graph: which services `tabletalk up` starts, in order. One list, used by the
supervisor, by `doctor` (what is expected) and checked against compose.yaml by the tests.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class ServiceSpec:
    """One child process: its role on the bus and the `tabletalk` arguments that start it."""

    role: str
    args: tuple[str, ...]

    def argv(self) -> list[str]:
        return [sys.executable, "-m", "tabletalk", *self.args]


ROUTER = ServiceSpec("router", ("router",))
# the first scene (seed 1) has one red and one blue block, for the README's first instruction
SIM = ServiceSpec("sim", ("sim", "--robot", "sim", "--seed", "1"))
MODEL = ServiceSpec("model", ("model",))
PROFILES = ServiceSpec("profiles", ("profiles",))  # database: platformdirs user data folder
ASSISTANT = ServiceSpec("assistant", ("assistant",))
SERVICES: tuple[ServiceSpec, ...] = (SIM, MODEL, PROFILES, ASSISTANT)


def recorder(path: str | Path | None = None, spawn: bool = False) -> tuple[ServiceSpec]:
    """The rerun recorder (`up --rerun PATH.rrd` / `--rerun-spawn`); never in the default graph.
    The path is made absolute, so the recording lands where the person asked."""
    args = ["record"]
    if path:
        args += ["--rerun", str(Path(path).expanduser().resolve())]
    if spawn:
        args.append("--spawn")
    return (ServiceSpec("recorder", tuple(args)),)


def graph(*extra: ServiceSpec) -> tuple[ServiceSpec, ...]:
    """Router first: every other service connects to it; ``extra`` (the recorder) last."""
    return (ROUTER, *SERVICES, *extra)


def expected_roles() -> list[str]:
    return [spec.role for spec in graph()]
