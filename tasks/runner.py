"""The evaluation runner: episodes closed loop against a simulator, scored on physical state.

Planning episodes run the one closed loop (tasks.episode) under a policy: ``strict`` (the
default here, what the training data is made with) or the assistant's. The simulator is
anything with the :class:`SimPort` methods: over the bus for `tabletalk
eval` (bus.sim_client.SimClient), or in-process for data generation.
"""

from __future__ import annotations

import random
import zlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Protocol

import msgspec
import numpy as np

from bus.sim_client import DisturbanceRefused, SceneRefused, SkillRefused
from bus.sim_messages import Disturbance, Observation, ResetRequest, SkillResult
from tasks.base import Episode, Rejected, Split, StepRecord, Task
from tasks.episode import STRICT, Policy, run_instruction

MAX_RESAMPLES = 60
SPLIT_SEED_OFFSET = {"train": 1_000_000, "test": 0, "color": 2_000_000, "paraphrase": 3_000_000,
                     "disturb": 4_000_000}  # fmt: skip
DISTURB_AFTER_STEPS = 1
DISTURB_ATTEMPTS = 3  # targets tried before the episode goes on undisturbed


class SimPort(Protocol):
    def reset(self, request: ResetRequest) -> Observation: ...
    def skill(self, text: str) -> SkillResult: ...
    def state(self) -> Observation: ...
    def disturb(self, disturbance: Disturbance) -> Observation: ...
    def frame(self, size: int) -> np.ndarray: ...  # (size, size, 3) uint8 RGB, top camera


class Planner(Protocol):
    name: str

    def answer(self, task: Task, episode: Episode, obs: Observation) -> str: ...
    def next_step(
        self, task: Task, episode: Episode, obs: Observation, history: list[StepRecord]
    ) -> str: ...
    def verify(self, step: str, obs: Observation) -> str | None:
        """Failure detection ("yes"/"no") for a step just run; None: this planner has none."""
        ...


class EpisodeResult(msgspec.Struct):
    task: str
    seed: int
    n_objects: int
    split: str
    question: str
    score: bool  # correct answer (qa), success (plan), prediction == truth (binary)
    predicted: str = ""
    expected: str = ""
    steps: list[str] = []
    reasons: list[str] = []
    replans: int = 0  # fresh starts the episode loop's policy made


class LocalSimClient:
    """The SimPort protocol over an in-process world (anything with ``reset_request``,
    ``do`` and ``disturb``, e.g. sim_host.env.TabletopEnv): for data generation and
    baselines, without a bus in between."""

    def __init__(self, env) -> None:
        self.env = env

    def reset(self, request: ResetRequest) -> Observation:
        try:
            return self.env.reset_request(request)
        except ValueError as error:
            raise SceneRefused(str(error)) from None

    def skill(self, text: str, world: str = "") -> SkillResult:
        try:
            return self.env.do(text, world)
        except ValueError as error:
            raise SkillRefused(str(error)) from None

    def state(self) -> Observation:
        return self.env.observe()

    def disturb(self, disturbance: Disturbance) -> Observation:
        try:
            return self.env.disturb(disturbance)
        except ValueError as error:
            raise DisturbanceRefused(str(error)) from None

    def frame(self, size: int) -> np.ndarray:
        return self.env.render(size, size, "top", segmentation=False)[0]


def episode_seed(task_id: str, n_objects: int, index: int, base_seed: int, split: Split) -> int:
    """A stable seed per (task, object count, episode index); disjoint across splits."""
    key = f"{task_id}:{n_objects}:{index}".encode()
    return SPLIT_SEED_OFFSET[split] + base_seed * 100_003 + zlib.crc32(key) % 1_000_003


@dataclass
class EpisodeRun:
    """Everything that happened in one episode (what training data is made from)."""

    episode: Episode
    initial: Observation
    record: list[StepRecord] = field(default_factory=list)
    # what the planner saw and the right output: (observation, steps so far, next step or
    # the expected answer); training examples are made from these
    prompts: list[tuple[Observation, list[str], str]] = field(default_factory=list)


def start_episode(
    task: Task, sim: SimPort, n_objects: int, split: Split, seed: int
) -> tuple[Episode, Observation]:
    """Sample and build a usable episode, resampling draws the physics made degenerate."""
    rng = random.Random(seed)
    last = ""
    for attempt in range(MAX_RESAMPLES):
        episode = task.sample(rng, n_objects, split, seed)
        if split == "disturb" and task.kind == "plan":
            episode.disturb_after = DISTURB_AFTER_STEPS
        try:
            obs = sim.reset(ResetRequest(seed=seed * 31 + attempt, scene=episode.scene))
            task.bind(episode, obs)
        except (Rejected, SceneRefused) as why:
            last = str(why)
            continue
        return episode, obs
    raise RuntimeError(f"{task.id}: no usable scene in {MAX_RESAMPLES} draws (last: {last})")


def _run_skills(sim: SimPort, skills: list[str], stop_on_failure: bool) -> list[StepRecord]:
    records = []
    for text in skills:
        result = sim.skill(text)
        records.append(StepRecord(text, result.ok, result.reason, result.observation))
        if stop_on_failure and not records[-1].ok:
            break
    return records


def _disturbance(episode: Episode, obs: Observation, rng: random.Random) -> Disturbance | None:
    """Move one object the task cares about (else any loose one) somewhere else on the table;
    None when nothing is loose (everything held or a receptacle)."""
    goal_ids = [v for v in vars(episode.goal).values() if isinstance(v, int) and v > 0]
    loose = [o.id for o in obs.objects if not o.in_gripper and o.kind != "receptacle"]
    candidates = [i for i in goal_ids if i in loose] or loose
    if not candidates:
        return None
    xs = [p[0] for p in obs.regions.values()]
    ys = [p[1] for p in obs.regions.values()]
    to = [rng.uniform(min(xs), max(xs)), rng.uniform(min(ys), max(ys))]
    return Disturbance(object=rng.choice(candidates), kind="move", to=to)


def _apply_disturbance(
    sim: SimPort, episode: Episode, obs: Observation, rng: random.Random
) -> Observation:
    """Move an object, trying other targets when the sim finds no room; the observation
    after it (unchanged when nothing could be moved)."""
    for _ in range(DISTURB_ATTEMPTS):
        disturbance = _disturbance(episode, obs, rng)
        if disturbance is None:
            return obs
        try:
            return sim.disturb(disturbance)
        except DisturbanceRefused:
            continue
    return obs


class _BoundPlanner:
    """A benchmark planner as the episode loop's planner for one episode."""

    def __init__(self, planner: Planner, task: Task, episode: Episode) -> None:
        self.planner, self.task, self.episode = planner, task, episode

    def next_step(self, obs: Observation, history: list[StepRecord]) -> str:
        return self.planner.next_step(self.task, self.episode, obs, history)


def run_episode(
    task: Task, planner: Planner, sim: SimPort, n_objects: int, split: Split, seed: int,
    on_run: Callable[[EpisodeRun], None] | None = None, policy: Policy = STRICT,
) -> EpisodeResult:  # fmt: skip
    episode, obs = start_episode(task, sim, n_objects, split, seed)
    run = EpisodeRun(episode, obs)
    base = EpisodeResult(task.id, seed, n_objects, split, episode.question, False)
    if task.kind in ("qa", "binary"):
        before = _run_skills(sim, task.probe_before(episode), stop_on_failure=False)
        asked = before[-1].observation if before else obs
        predicted = planner.answer(task, episode, asked)
        after = _run_skills(sim, task.probe_after(episode), stop_on_failure=True)
        expected = task.expected(episode, asked, after or None)
        run.record = [*before, *after]
        run.prompts.append((asked, [], expected))
        if on_run:
            on_run(run)
        return msgspec.structs.replace(
            base, score=predicted == expected, predicted=predicted, expected=expected,
            steps=[r.step for r in run.record], reasons=[r.reason for r in run.record],
        )  # fmt: skip
    rng = random.Random(seed ^ 0x5EED)

    def disturb(record: list[StepRecord]) -> Observation | None:
        if episode.disturb_after != len(record):
            return None
        return _apply_disturbance(sim, episode, record[-1].observation, rng)

    outcome = run_instruction(
        episode.goal, episode.constraints, episode.step_budget, sim,
        _BoundPlanner(planner, task, episode), policy, obs,
        verify=planner.verify, after_step=disturb, refused=(SkillRefused,),
    )  # fmt: skip
    run.record, run.prompts = outcome.record, outcome.prompts
    if on_run:
        on_run(run)
    return msgspec.structs.replace(
        base, score=outcome.achieved, steps=[r.step for r in run.record],
        reasons=[r.reason for r in run.record], replans=outcome.replans,
    )  # fmt: skip


# --- scoring ----------------------------------------------------------------------------------
class TaskScore(msgspec.Struct):
    metric: str
    value: float
    n: int


def f1(pairs: Iterable[tuple[str, str]], positive: str = "yes") -> float:
    """F1 of the positive answer; 1.0 when there are no positives predicted or expected."""
    tp = fp = fn = 0
    for predicted, expected in pairs:
        tp += predicted == positive and expected == positive
        fp += predicted == positive and expected != positive
        fn += predicted != positive and expected == positive
    return 1.0 if tp + fp + fn == 0 else 2 * tp / (2 * tp + fp + fn)


def score(task: Task, results: list[EpisodeResult]) -> TaskScore:
    if task.metric == "f1":
        value = f1((r.predicted, r.expected) for r in results)
    else:
        value = sum(r.score for r in results) / len(results) if results else 0.0
    return TaskScore(task.metric, value, len(results))
