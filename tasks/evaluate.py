"""Run a suite: every task, N episodes each (object counts in turn), spread over one or more
simulators and scored into one table. Each simulator gets its own thread."""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import msgspec

from tasks.base import Split
from tasks.episode import DEFAULT, policy_named
from tasks.prompts import custom_wording
from tasks.runner import (
    EpisodeResult,
    Planner,
    SimPort,
    TaskScore,
    episode_seed,
    run_episode,
    score,
)
from tasks.suites import object_counts, suite_tasks

PROGRESS_EVERY_S = 2.0


class EvalReport(msgspec.Struct):
    planner: str
    suite: str
    objects: str
    seed: int
    split: str
    episodes: int  # per task, object counts taken in turn
    results: dict[str, TaskScore]
    failures: list[EpisodeResult] = []
    policy: str = "strict"  # the episode loop's policy (tasks.episode); reports before it: strict
    checkpoint_sha256: str = ""  # the model's weights (planner model), else ""
    templates_sha256: str = ""  # a --templates file's wording (its families only), else ""
    commit: str = ""  # the git commit the code was at ("+dirty" with uncommitted changes)


@dataclass(frozen=True)
class EvalConfig:
    planner: str
    suite: str
    objects: str
    episodes: int
    seed: int = 0
    split: Split = "test"
    policy: str = DEFAULT.name
    # a person's wording, {family: templates} (tasks.prompts.parse_wording): only those
    # families run, on the split's own episodes, worded with these templates
    templates: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        in_suite = {t.id for t in suite_tasks(self.suite)}  # ValueError names an unknown suite
        missing = sorted(set(self.templates) - in_suite)
        if missing:
            raise ValueError(f"templates for {missing}: not in suite {self.suite!r}")
        policy_named(self.policy)
        object_counts(self.objects)
        if self.episodes < 1:
            raise ValueError(f"bad episode count {self.episodes}: need at least 1")


def evaluate(
    config: EvalConfig,
    sims: list[SimPort],
    make_planner: Callable[[int, SimPort], Planner],
    progress: Callable[[str], None] = lambda _: None,
) -> EvalReport:
    worded = config.templates
    tasks = [t for t in suite_tasks(config.suite) if not worded or t.id in worded]
    jobs: queue.Queue[tuple[str, int, int]] = queue.Queue()
    counts = object_counts(config.objects)
    for task in tasks:
        for index in range(config.episodes):
            jobs.put((task.id, counts[index % len(counts)], index))
    total = jobs.qsize()
    by_id = {t.id: t for t in tasks}
    policy = policy_named(config.policy)
    results: list[EpisodeResult] = []
    errors: list[BaseException] = []
    lock = threading.Lock()

    def worker(sim: SimPort, worker_index: int) -> None:
        planner = make_planner(config.seed * 1000 + worker_index, sim)
        while not errors:
            try:
                task_id, n, index = jobs.get_nowait()
            except queue.Empty:
                return
            seed = episode_seed(task_id, n, index, config.seed, config.split)
            try:
                result = run_episode(
                    by_id[task_id], planner, sim, n, config.split, seed, policy=policy
                )
            except BaseException as error:
                errors.append(error)
                return
            with lock:
                results.append(result)

    threads = [
        threading.Thread(target=worker, args=(s, i), daemon=True) for i, s in enumerate(sims)
    ]
    start = time.monotonic()
    with custom_wording(config.templates):
        for thread in threads:
            thread.start()
        while any(t.is_alive() for t in threads):
            for thread in threads:
                thread.join(timeout=PROGRESS_EVERY_S / len(threads))
            done = len(results)
            rate = done / max(time.monotonic() - start, 1e-9)
            eta = (total - done) / rate if rate else float("inf")
            progress(f"{done}/{total} episodes  {rate:.1f}/s  eta {eta:.0f} s")
    if errors:
        raise errors[0]
    scores = {}
    for task in tasks:
        mine = [r for r in results if r.task == task.id]
        scores[task.id] = score(task, mine)
    return EvalReport(
        planner=make_planner(0, sims[0]).name, suite=config.suite, objects=config.objects,
        seed=config.seed, split=config.split, episodes=config.episodes, results=scores,
        policy=policy.name,
        failures=sorted((r for r in results if not r.score), key=lambda r: (r.task, r.seed)),
    )  # fmt: skip


def format_table(report: EvalReport) -> str:
    tasks = {t.id: t for t in suite_tasks(report.suite)}
    lines = [
        f"planner {report.planner}  suite {report.suite}  objects {report.objects}  "
        f"split {report.split}  seed {report.seed}  episodes/task {report.episodes}  "
        f"policy {report.policy}",
        f"{'task':<5} {'family':<22} {'metric':<9} {'value':>7} {'n':>5}",
    ]
    for task_id, s in report.results.items():
        value = f"{s.value:.3f}" if s.metric == "f1" else f"{100 * s.value:.1f}%"
        lines.append(f"{task_id:<5} {tasks[task_id].title:<22} {s.metric:<9} {value:>7} {s.n:>5}")
    return "\n".join(lines)
