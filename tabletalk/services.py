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
    label: str = ""  # what the logs call it, where the role alone does not tell ("sim r3")

    def argv(self) -> list[str]:
        return [sys.executable, "-m", "tabletalk", *self.args]

    @property
    def name(self) -> str:
        return self.label or self.role


ROUTER = ServiceSpec("router", ("router",))
# the first scene (seed 1) has one red and one blue block, for the README's first instruction
SIM_SEED = "1"
SIM = ServiceSpec("sim", ("sim", "--robot", "sim", "--seed", SIM_SEED))
MAX_ROBOTS = 16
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


def fleet(robots: int) -> tuple[ServiceSpec, ...]:
    """The sims: the one robot "sim", or a fleet r1 .. rN (`up --robots N`), each starting
    from the same first scene, served by the one model host."""
    if not 1 <= robots <= MAX_ROBOTS:
        raise ValueError(f"bad robots {robots!r}: 1 to {MAX_ROBOTS}")
    if robots == 1:
        return (SIM,)
    return tuple(
        ServiceSpec("sim", ("sim", "--robot", name, "--seed", SIM_SEED), label=f"sim {name}")
        for name in robot_names(robots)
    )


def robot_names(robots: int) -> list[str]:
    """What `up --robots N` names its robots ("sim" alone)."""
    return ["sim"] if robots == 1 else [f"r{k}" for k in range(1, robots + 1)]


def graph(*extra: ServiceSpec, robots: int = 1) -> tuple[ServiceSpec, ...]:
    """Router first: every other service connects to it; ``extra`` (the recorder) last."""
    rest = tuple(spec for spec in SERVICES if spec is not SIM)
    return (ROUTER, *fleet(robots), *rest, *extra)


def expected_roles() -> list[str]:
    return [spec.role for spec in graph()]
