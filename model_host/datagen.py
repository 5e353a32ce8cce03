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

from bus.images import to_png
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
    frame: bytes = b""  # PNG of the top camera when the prompt was asked (ViT data only)


@dataclass(frozen=True)
class DataMix:
    """How many oracle episodes of each kind; object counts are taken in turn."""

    episodes: int  # per task, training templates, objects named by entity token
    qa_episodes: int = 0  # extra per question family (q1-q4, af, fd): one example each
    color_episodes: int = 0  # per task whose wording names objects (colour style)
    disturb_episodes: int = 0  # per planning task, an object moved after the first step
    counts: tuple[int, ...] = (3, 4, 5)
    seed: int = 0
    frame_size: int = 0  # > 0: every example carries a camera frame of this size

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
    frame_size: int = 0


class FrameRecorder:
    """The oracle, photographing the scene each time it is asked: a planner is asked once per
    entry of EpisodeRun.prompts, so the frames line up with the prompts."""

    name = "oracle"

    def __init__(self, planner, sim: LocalSimClient, size: int) -> None:
        self.planner, self.sim, self.size = planner, sim, size
        self.frames: list[bytes] = []

    def answer(self, task, episode, obs):
        self.frames.append(to_png(self.sim.frame(self.size)))
        return self.planner.answer(task, episode, obs)

    def next_step(self, task, episode, obs, history):
        self.frames.append(to_png(self.sim.frame(self.size)))
        return self.planner.next_step(task, episode, obs, history)

    def verify(self, step, obs):
        return self.planner.verify(step, obs)


def qa_prompt(question: str) -> str:
    return f"Q: {question} A:"


def examples_from_run(
    run: EpisodeRun, style: str = "train", frames: list[bytes] | None = None
) -> list[Example]:
    episode = run.episode
    frames = frames or [b""] * len(run.prompts)
    out = []
    for (obs, steps, answer), frame in zip(run.prompts, frames, strict=True):
        if steps or (episode.step_budget and not episode.answer and _is_plan(episode.task_id)):
            body = planning_prompt(episode.question, steps)
        else:
            body = qa_prompt(episode.question)
        out.append(Example(body, answer, obs, episode.task_id, style, frame))
    return out


def _is_plan(task_id: str) -> bool:
    return all_tasks()[task_id].kind == "plan"


def run_job(env, job: Job) -> Iterator[Example]:
    """``job.episodes`` oracle episodes of one task in one style, from train seeds."""
    sim, task = LocalSimClient(env), all_tasks()[job.task]
    for index in range(job.episodes):
        n = job.counts[index % len(job.counts)]
        seed = episode_seed(job.task, n, STYLE_INDEX_OFFSET[job.style] + index, job.seed, "train")
        planner = OraclePlanner()
        if job.frame_size:
            planner = FrameRecorder(planner, sim, job.frame_size)
        runs: list[EpisodeRun] = []
        run_episode(task, planner, sim, n, job.style, seed, on_run=runs.append)
        for run in runs:
            yield from examples_from_run(run, job.style, getattr(planner, "frames", None))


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
        plain = mix.episodes + (mix.qa_episodes if kind != "plan" else 0)
        jobs.append(Job(task_id, "train", plain, mix.counts, mix.seed, mix.frame_size))
        if mix.color_episodes and task_id in COLOUR_STYLE_TASKS:
            jobs.append(Job(task_id, "color", mix.color_episodes, mix.counts, mix.seed,
                            mix.frame_size))  # fmt: skip
        if mix.disturb_episodes and kind == "plan":
            jobs.append(Job(task_id, "disturb", mix.disturb_episodes, mix.counts, mix.seed,
                            mix.frame_size))  # fmt: skip
    return [j for j in jobs if j.episodes > 0]


# the families whose instructions name objects through tasks.prompts.reference, so that the
# colour style words them differently (the rest read the same in every style)
COLOUR_STYLE_TASKS = frozenset({"p1", "p2", "p3", "l1", "l2", "c1", "c2", "c3"})


def _worker_run(job: Job) -> list[Example]:
    from sim_host.env import TabletopEnv  # the physics, in this worker process

    return list(run_job(TabletopEnv(f"datagen-{job.task}-{job.style}"), job))


def build(
    mix: DataMix, task_ids: tuple[str, ...], workers: int = 1, cache_dir: Path | None = None,
    progress: Callable[[str], None] = print,
) -> list[Example]:  # fmt: skip
    """Every job's examples, in job order (so the result does not depend on ``workers``).
    With ``cache_dir`` each finished job is kept, so a run that stops part-way (or a second
    model on the same mixture) generates only what is missing."""
    jobs = jobs_for(mix, task_ids)
    key = mix.key(task_ids)
    paths = [None if cache_dir is None else cache_dir / key / f"{i:03d}-{j.task}-{j.style}.msgpack"
             for i, j in enumerate(jobs)]  # fmt: skip
    results: dict[int, list[Example]] = {}
    for i, path in enumerate(paths):
        if path is not None and path.exists():
            results[i] = msgspec.msgpack.decode(path.read_bytes(), type=list[Example])
    missing = [i for i in range(len(jobs)) if i not in results]
    if results:
        progress(f"data: {len(results)}/{len(jobs)} jobs from {cache_dir / key}")
    start = time.monotonic()
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        todo = [jobs[i] for i in missing]
        chunks = map(_worker_run, todo) if workers == 1 else pool.map(_worker_run, todo)
        for i, examples in zip(missing, chunks, strict=True):
            results[i] = examples
            if paths[i] is not None:
                paths[i].parent.mkdir(parents=True, exist_ok=True)
                tmp = paths[i].with_suffix(".tmp")
                tmp.write_bytes(msgspec.msgpack.encode(examples))
                tmp.replace(paths[i])
            progress(
                f"data: {len(results)}/{len(jobs)} jobs ({jobs[i].task} {jobs[i].style}), "
                f"{sum(map(len, results.values()))} examples, {time.monotonic() - start:.0f} s"
            )
    return [e for i in range(len(jobs)) for e in results[i]]
