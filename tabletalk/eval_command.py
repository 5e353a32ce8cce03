"""`tabletalk eval`: wires planners and simulators for tasks.evaluate.

Without --robot it starts a private graph (a router and --workers sim processes) so the run
is reproducible and leaves any running stack alone; with --robot it uses that running sim.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import msgspec

from bus.liveliness import LiveService
from bus.session import BusConfig, open_session
from bus.sim_client import SimClient
from tabletalk.local_graph import LocalGraph
from tasks.evaluate import EvalConfig, EvalReport, evaluate, format_table
from tasks.oracle import OraclePlanner
from tasks.prompts import parse_wording
from tasks.random_planner import RandomPlanner

GIT_TIMEOUT_S = 10.0


def planner_factory(name: str, checkpoint: str | None):
    """A function seed -> planner; the model is loaded once and shared by the workers."""
    if name == "oracle":
        return lambda seed, sim: OraclePlanner()
    if name == "random":
        return lambda seed, sim: RandomPlanner(seed)
    from model_host.planner import DEFAULT_CHECKPOINT, LoadedModel, ModelPlanner

    try:
        model = LoadedModel(checkpoint or DEFAULT_CHECKPOINT)
    except FileNotFoundError as error:
        raise SystemExit(f"tabletalk eval: {error} (train one with `tabletalk train`)") from None
    # one model for every worker; a ViT model asks its worker's sim for camera frames
    return lambda seed, sim: ModelPlanner(model, sim.frame if model.needs_frames else None)


def _print(report: EvalReport, as_json: bool, show_failures: bool) -> None:
    if as_json:
        shown = report if show_failures else msgspec.structs.replace(report, failures=[])
        print(msgspec.json.encode(shown).decode())
        return
    print(format_table(report))
    if show_failures:
        for f in report.failures:
            steps = "; ".join(f"{s} ({r or 'ok'})" for s, r in zip(f.steps, f.reasons, strict=True))
            outcome = steps or f"answered {f.predicted!r}, expected {f.expected!r}"
            print(f"  FAIL {f.task} n={f.n_objects} seed={f.seed}: {f.question} -> {outcome}")


def read_templates(path: str) -> tuple[dict[str, tuple[str, ...]], str]:
    """A --templates file's wording, checked (ValueError names what is wrong), and the
    sha256 of the bytes it was read from: which wording a number belongs to."""
    try:
        data = Path(path).read_bytes()
        raw = json.loads(data.decode("utf-8"))
    except OSError as error:
        raise ValueError(f"cannot read --templates {path}: {error.strerror}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"--templates {path} is not JSON: {error}") from None
    return parse_wording(raw), hashlib.sha256(data).hexdigest()


def main(
    bus: BusConfig, config: EvalConfig, workers: int, robot: str | None, as_json: bool,
    show_failures: bool, checkpoint: str | None = None, templates_sha256: str = "",
) -> int:  # fmt: skip
    make_planner = planner_factory(config.planner, checkpoint)

    def progress(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    if robot is not None:
        with open_session(bus) as session:
            report = evaluate(config, [SimClient(session, robot)], make_planner, progress)
    else:
        robots = [f"eval{i}" for i in range(workers)]
        services = [["sim", "--robot", r, "--publish-hz", "0", "--camera-hz", "0"] for r in robots]
        with LocalGraph(services, [LiveService("sim", r) for r in robots]) as graph:
            sims = [SimClient(graph.session, r) for r in robots]
            report = evaluate(config, sims, make_planner, progress)
    report = msgspec.structs.replace(
        report,
        checkpoint_sha256=_weights_of(config.planner, checkpoint),
        templates_sha256=templates_sha256,
        commit=code_commit(),
    )
    _print(report, as_json, show_failures)
    return 0


def _weights_of(planner: str, checkpoint: str | None) -> str:
    if planner != "model":
        return ""
    from model_host.planner import DEFAULT_CHECKPOINT, weights_sha256

    return weights_sha256(checkpoint or DEFAULT_CHECKPOINT)


def code_commit() -> str:
    """The git commit of the code that ran ("+dirty" when it had uncommitted changes), or
    "unknown" outside a git checkout (an installed image)."""
    root = Path(__file__).resolve().parent.parent

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(root), *args], capture_output=True, text=True, check=True,
            timeout=GIT_TIMEOUT_S,
        ).stdout.strip()  # fmt: skip

    try:
        commit = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")
