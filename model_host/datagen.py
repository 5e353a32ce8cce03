"""Training data from the oracle: seeded, reproducible episodes of the full task mixture run
in-process on the physics, turned into (prompt body, observation, answer) examples.

Planning steps use PaLM-E's loop format ``Human: <instruction> Robot: <steps so far>. I see
<observation>.`` → the next step or ``done``; questions use ``Q: … A:``. The entity
referrals ``Obj 1 is <obj_1>. …`` are added when the example is encoded
(model_host.batching), so one data set serves models with and without them.

Besides the plain training style the mixture has episodes whose objects are named by colour
("the red block") and planning episodes in which an object is moved after the first step
(recovery). Both use seeds from the train range; the colour, paraphrase and disturb
evaluation splits keep their own seeds, and the paraphrase templates are never trained on.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path

import msgspec

from bus.sim_messages import Observation
from tasks.base import Split
from tasks.oracle import OraclePlanner
from tasks.prompts import planning_prompt
from tasks.runner import EpisodeRun, LocalSimClient, episode_seed, run_episode
from tasks.suites import all_tasks

# a style's episode indices start here, so its train seeds differ from the plain style's
STYLE_INDEX_OFFSET: dict[str, int] = {"train": 0, "color": 1_000_000, "disturb": 2_000_000}
DATA_FORMAT = 2  # bump when Example or the prompt formats change: old caches are not reused


class Example(msgspec.Struct, frozen=True):
    body: str  # the prompt after the entity referrals
    answer: str
    observation: Observation
    task: str
    style: str = "train"


@dataclass(frozen=True)
class DataMix:
    """How many oracle episodes of each kind; object counts are taken in turn."""

    episodes: int  # per task, training templates, objects named by entity token
    qa_episodes: int = 0  # extra per question family (q1-q4, af, fd): one example each
    color_episodes: int = 0  # per task whose wording names objects (colour style)
    disturb_episodes: int = 0  # per planning task, an object moved after the first step
    counts: tuple[int, ...] = (3, 4, 5)
    seed: int = 0

    def key(self, tasks: tuple[str, ...]) -> str:
        text = repr((DATA_FORMAT, asdict(self), tasks)).encode()
        return hashlib.sha256(text).hexdigest()[:12]


@dataclass(frozen=True)
class Job:
    task: str
    style: Split
    episodes: int
    counts: tuple[int, ...]
    seed: int


def qa_prompt(question: str) -> str:
    return f"Q: {question} A:"


def examples_from_run(run: EpisodeRun, style: str = "train") -> list[Example]:
    episode = run.episode
    out = []
    for obs, steps, answer in run.prompts:
        if steps or (episode.step_budget and not episode.answer and _is_plan(episode.task_id)):
            body = planning_prompt(episode.question, steps)
        else:
            body = qa_prompt(episode.question)
        out.append(Example(body, answer, obs, episode.task_id, style))
    return out


def _is_plan(task_id: str) -> bool:
    return all_tasks()[task_id].kind == "plan"


def run_job(env, job: Job) -> Iterator[Example]:
    """``job.episodes`` oracle episodes of one task in one style, from train seeds."""
    sim, planner, task = LocalSimClient(env), OraclePlanner(), all_tasks()[job.task]
    for index in range(job.episodes):
        n = job.counts[index % len(job.counts)]
        seed = episode_seed(job.task, n, STYLE_INDEX_OFFSET[job.style] + index, job.seed, "train")
        runs: list[EpisodeRun] = []
        run_episode(task, planner, sim, n, job.style, seed, on_run=runs.append)
        for run in runs:
            yield from examples_from_run(run, job.style)


def generate(
    env, task_ids: tuple[str, ...], counts: tuple[int, ...], episodes: int, seed: int,
    style: Split = "train",
) -> Iterator[Example]:  # fmt: skip
    """``episodes`` per task in one style, from seeds disjoint from evaluation."""
    for task_id in task_ids:
        yield from run_job(env, Job(task_id, style, episodes, counts, seed))


def jobs_for(mix: DataMix, task_ids: tuple[str, ...]) -> list[Job]:
    tasks = all_tasks()
    jobs = []
    for task_id in task_ids:
        kind = tasks[task_id].kind
        jobs.append(Job(task_id, "train", mix.episodes + (mix.qa_episodes if kind != "plan" else 0),
                        mix.counts, mix.seed))  # fmt: skip
        if mix.color_episodes and task_id in COLOUR_STYLE_TASKS:
            jobs.append(Job(task_id, "color", mix.color_episodes, mix.counts, mix.seed))
        if mix.disturb_episodes and kind == "plan":
            jobs.append(Job(task_id, "disturb", mix.disturb_episodes, mix.counts, mix.seed))
    return [j for j in jobs if j.episodes > 0]


# the families whose instructions name objects through tasks.prompts.reference, so that the
# colour style words them differently (the rest read the same in every style)
COLOUR_STYLE_TASKS = frozenset({"p1", "p2", "l1", "c1", "c2", "c3"})


def _worker_run(job: Job) -> list[Example]:
    from sim_host.env import TabletopEnv  # the physics, in this worker process

    return list(run_job(TabletopEnv(f"datagen-{job.task}-{job.style}"), job))


def build(
    mix: DataMix, task_ids: tuple[str, ...], workers: int = 1, cache_dir: Path | None = None,
    progress: Callable[[str], None] = print,
) -> list[Example]:  # fmt: skip
    """Every job's examples, in job order (so the result does not depend on ``workers``),
    read from ``cache_dir`` when the same mixture was generated before."""
    cache = None if cache_dir is None else cache_dir / f"data-{mix.key(task_ids)}.msgpack"
    if cache is not None and cache.exists():
        examples = msgspec.msgpack.decode(cache.read_bytes(), type=list[Example])
        progress(f"data: {len(examples)} examples from {cache}")
        return examples
    jobs = jobs_for(mix, task_ids)
    start = time.monotonic()
    results: list[list[Example]] = []
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        chunks = map(_worker_run, jobs) if workers == 1 else pool.map(_worker_run, jobs)
        for done, examples in enumerate(chunks, start=1):
            results.append(examples)
            job = jobs[done - 1]
            progress(
                f"data: {done}/{len(jobs)} jobs ({job.task} {job.style}), "
                f"{sum(map(len, results))} examples, {time.monotonic() - start:.0f} s"
            )
    examples = [e for chunk in results for e in chunk]
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        tmp = cache.with_suffix(".tmp")
        tmp.write_bytes(msgspec.msgpack.encode(examples))
        tmp.replace(cache)
    return examples
