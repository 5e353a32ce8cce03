"""`tabletalk bench fleet`: several robots on one model host, and two model hosts with one
killed mid-run.

For each fleet size (default 1, 4, 8) a private graph (a router, N sims r1 .. rN, one model
host) runs stacking episodes on every robot at once for ``seconds``: the real model plans
each step from the live observation, closed loop (agents.executor, as the assistant runs
it; no oracle). Per size: episodes finished per minute over all robots, the model step's
round trip as the executor sees it (p50/p99), and the model host's mean batch (requests it
decoded together per round, its own counters); each beside one robot's, measured in the same
run. ``replicas_2``: four robots on two model hosts, one killed a third of the way in: the
episodes that failed for it (ended by a service that stayed down, not by the model's plan),
and how the requests spread over the two (each host's count of those it served).
"""

from __future__ import annotations

import os
import signal
import threading
import time
from dataclasses import dataclass

import msgspec

from agents.compose import SubTask
from agents.executor import Executor
from bench.harness import Progress, Row, percentiles, ratio
from bus import keys
from bus.liveliness import LiveService, list_alive
from bus.messages import Ping, ServiceInfo
from bus.model_client import ModelClient
from bus.rpc import request
from bus.sim_client import SimClient
from bus.sim_messages import Observation, ResetRequest
from tabletalk.local_graph import LocalGraph
from tabletalk.services import robot_names
from tasks import thresholds as T
from tasks import world_view as W
from tasks.episode import PLAN_ENDINGS
from tasks.goals import StackGoal

OBJECTS = 3  # blocks per episode's scene: stack the first on the second
REPLICA_ROBOTS = 4
KILL_AT = 1 / 3  # of the replicas run: when one model host is killed
INFO_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class FleetBenchConfig:
    robots: tuple[int, ...] = (1, 4, 8)
    seconds: float = 60.0  # episodes run on every robot for this long, per fleet size
    threads: int = 0  # the model host's torch threads (0: torch's default)
    replicas: bool = True  # also the two-model-host run

    def __post_init__(self) -> None:
        if not self.robots or min(self.robots) < 1 or max(self.robots) > 16:
            raise ValueError(f"bad robots {self.robots}: each 1 to 16")
        if self.seconds <= 0:
            raise ValueError(f"bad seconds {self.seconds!r}: must be positive")


class Fleet(msgspec.Struct):
    episodes: int
    succeeded: int
    episodes_per_min: float
    step_p50_ms: float
    step_p99_ms: float
    model_batch_mean: float
    episodes_per_min_vs_one: float  # this size's episodes/min over one robot's
    step_p99_vs_one: float  # this size's step p99 over one robot's


class Replicas(msgspec.Struct):
    robots: int
    episodes: int
    episodes_per_min: float
    step_p99_ms: float
    killed_one_failed_episodes: int
    served: list[int]  # requests each model host served (the killed one: up to its death)


class FleetBench(msgspec.Struct):
    robots: dict[str, Fleet]
    replicas_2: Replicas | None
    seconds: float
    cores: int


class _TimedModel:
    """The executor's model port, timing each step's round trip."""

    def __init__(self, model: ModelClient, times: list[float], lock: threading.Lock) -> None:
        self.model, self.times, self.lock = model, times, lock

    def step(self, instruction: str, obs: Observation, steps: list[str]):
        t0 = time.perf_counter()
        reply = self.model.step(instruction, obs, steps)
        with self.lock:
            self.times.append(1000 * (time.perf_counter() - t0))
        return reply

    def answer(self, question: str, obs: Observation) -> str:
        return self.model.answer(question, obs)


@dataclass
class _Run:
    episodes: int = 0
    succeeded: int = 0
    stopped: int = 0  # ended by a service that stayed down


def _robot_loop(graph: LocalGraph, robot: str, until: float, times: list[float],
                lock: threading.Lock, run: _Run, seed: int) -> None:  # fmt: skip
    sim = SimClient(graph.session, robot)
    model = _TimedModel(ModelClient(graph.session), times, lock)

    def wait_for(role: str, timeout_s: float) -> bool:
        alive = any(s.role == role for s in list_alive(graph.session))
        if not alive:
            time.sleep(timeout_s)
        return alive

    while time.monotonic() < until:
        obs = sim.reset(ResetRequest(seed=seed, objects=OBJECTS))
        seed += 1
        blocks = W.blocks(obs)
        if len(blocks) < 2:
            continue
        top, bottom = blocks[0].id, blocks[1].id
        text = f"Stack <obj_{top}> on <obj_{bottom}>."
        task = SubTask(text, StackGoal(top, bottom), text, T.STACK_STEP_BUDGET)
        record = Executor(sim, model, _no_events, threading.Event(), wait_for).run([task])
        with lock:
            run.episodes += 1
            run.succeeded += record.success
            run.stopped += record.stopped not in PLAN_ENDINGS


def _no_events(*_kind: str, **_fields: object) -> None:
    """The executor's events have no chat to go to here."""


def _per_min(episodes: int, seconds: float) -> float:
    return 60 * episodes / seconds


def _model_counters(graph: LocalGraph, only: str | None = None) -> list[dict[str, str]]:
    """The live counters of each model host (or of the one with id ``only``)."""
    out = []
    for service in list_alive(graph.session):
        if service.role == "model" and only in (None, service.id):
            info = request(graph.session, keys.info("model", service.id), Ping(seq=0),
                           ServiceInfo, timeout_s=INFO_TIMEOUT_S)  # fmt: skip
            out.append(info.details)
    return out


def _model_id(argv: list[str]) -> str | None:
    """The ``--id`` of a model host's command line; None for any other process."""
    if "model" not in argv or "--id" not in argv:
        return None
    return argv[argv.index("--id") + 1]


def _mean_batch(details: list[dict[str, str]]) -> float:
    rounds = sum(int(d.get("rounds", 0)) for d in details)
    return sum(int(d.get("batched", 0)) for d in details) / rounds if rounds else 0.0


def _graph(robots: list[str], models: list[str], threads: int) -> LocalGraph:
    sims = [["sim", "--robot", r, "--publish-hz", "0", "--camera-hz", "0"] for r in robots]
    hosts = [["model", "--id", m, *(["--threads", str(threads)] if threads else [])]
             for m in models]  # fmt: skip
    expect = [LiveService("sim", r) for r in robots] + [LiveService("model", m) for m in models]
    return LocalGraph(sims + hosts, expect)


def _episodes(graph: LocalGraph, robots: list[str], seconds: float
              ) -> tuple[_Run, list[float], list[threading.Thread]]:  # fmt: skip
    """Start one episode loop per robot, for ``seconds``; the caller joins the threads."""
    run, times, lock = _Run(), [], threading.Lock()
    until = time.monotonic() + seconds
    threads = [
        threading.Thread(target=_robot_loop, args=(graph, r, until, times, lock, run, 1000 * k),
                         daemon=True)
        for k, r in enumerate(robots)
    ]  # fmt: skip
    for t in threads:
        t.start()
    return run, times, threads


def _fleet(n: int, config: FleetBenchConfig, progress: Progress) -> tuple[_Run, list[float], float]:
    robots = robot_names(n)
    progress(f"{n} robot(s) on one model host for {config.seconds:g} s ...")
    with _graph(robots, ["fleet"], config.threads) as graph:
        run, times, threads = _episodes(graph, robots, config.seconds)
        for t in threads:
            t.join()
        return run, times, _mean_batch(_model_counters(graph))


def _replicas(config: FleetBenchConfig, progress: Progress) -> Replicas:
    robots = robot_names(REPLICA_ROBOTS)
    progress(f"{REPLICA_ROBOTS} robots on two model hosts for {config.seconds:g} s, "
             f"one killed at {KILL_AT * config.seconds:.0f} s ...")  # fmt: skip
    with _graph(robots, ["a", "b"], config.threads) as graph:
        run, times, threads = _episodes(graph, robots, config.seconds)
        time.sleep(KILL_AT * config.seconds)
        victim = next(p for p in graph.processes if _model_id(p.args) == "a")
        served_a = int(_model_counters(graph, "a")[0].get("served", 0))  # up to its death
        os.kill(victim.pid, signal.SIGKILL)
        for t in threads:
            t.join()
        served = [served_a, int(_model_counters(graph, "b")[0].get("served", 0))]
    p99 = percentiles(times, 0.99)[0] if times else 0.0
    return Replicas(REPLICA_ROBOTS, run.episodes, _per_min(run.episodes, config.seconds), p99,
                    run.stopped, served)  # fmt: skip


def run(config: FleetBenchConfig, progress: Progress) -> FleetBench:
    measured: dict[int, tuple[_Run, list[float], float]] = {}
    for n in sorted({1, *config.robots}):
        measured[n] = _fleet(n, config, progress)
    one_run, one_times, _ = measured[1]
    one_rate = _per_min(one_run.episodes, config.seconds)
    one_p99 = percentiles(one_times, 0.99)[0] if one_times else 0.0
    fleets = {}
    for n in config.robots:
        r, times, batch = measured[n]
        p50, p99 = percentiles(times, 0.5, 0.99) if times else (0.0, 0.0)
        rate = _per_min(r.episodes, config.seconds)
        fleets[str(n)] = Fleet(r.episodes, r.succeeded, rate, p50, p99, batch,
                               ratio(rate, one_rate), ratio(p99, one_p99))  # fmt: skip
    replicas = _replicas(config, progress) if config.replicas else None
    return FleetBench(fleets, replicas, config.seconds, os.cpu_count() or 0)


def rows(b: FleetBench) -> list[Row | str]:
    one = b.robots.get("1")
    out: list[Row | str] = []
    for n, f in b.robots.items():
        out += [
            Row(f"{n} robot(s): episodes / min", f.episodes_per_min,
                one.episodes_per_min if one else None, f.episodes_per_min_vs_one,
                f"({f.succeeded} of {f.episodes} stacked; baseline: one robot)"),
            Row("  model step p50 / p99 ms", f.step_p50_ms, f.step_p99_ms),
            Row("  model step p99 ms vs one robot", f.step_p99_ms,
                one.step_p99_ms if one else None, f.step_p99_vs_one),
            Row("  model mean batch", f.model_batch_mean),
        ]  # fmt: skip
    if b.replicas_2 is not None:
        r = b.replicas_2
        out += [
            Row(f"2 model hosts, {r.robots} robots: episodes / min", r.episodes_per_min),
            Row("  episodes failed for the killed host", r.killed_one_failed_episodes,
                note=f"(of {r.episodes}; requests served per host: {r.served})"),
        ]  # fmt: skip
    out.append(f"{b.cores} cores: every sim and the model host share them")
    return out
