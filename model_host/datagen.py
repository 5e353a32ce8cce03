"""Training data from the oracle: seeded, reproducible episodes of the full task mixture run
in-process on the physics, turned into (prompt, observation, answer) examples.

Planning steps use PaLM-E's loop format ``Human: <instruction> Robot: <steps so far>. I see
<observation>.`` → the next step or ``done``; questions use ``Q: … A:``. Every prompt starts
with the entity referrals ``Obj 1 is <obj_1>. …``; the model fills each ``<obj_j>`` after
"is" and each ``<observation>`` with object embeddings.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from bus.sim_messages import Observation
from tasks.base import Split
from tasks.oracle import OraclePlanner
from tasks.prompts import entity_prefix, planning_prompt
from tasks.runner import EpisodeRun, LocalSimClient, episode_seed, run_episode
from tasks.suites import all_tasks


@dataclass(frozen=True)
class Example:
    prompt: str
    answer: str
    observation: Observation
    task: str


def qa_prompt(question: str) -> str:
    return f"Q: {question} A:"


def examples_from_run(run: EpisodeRun) -> list[Example]:
    episode = run.episode
    out = []
    for obs, steps, answer in run.prompts:
        if steps or (episode.step_budget and not episode.answer and _is_plan(episode.task_id)):
            body = planning_prompt(episode.question, steps)
        else:
            body = qa_prompt(episode.question)
        out.append(Example(f"{entity_prefix(obs)} {body}", answer, obs, episode.task_id))
    return out


def _is_plan(task_id: str) -> bool:
    return all_tasks()[task_id].kind == "plan"


def generate(
    env, task_ids: tuple[str, ...], counts: tuple[int, ...], episodes: int, seed: int,
    split: Split = "train",
) -> Iterator[Example]:  # fmt: skip
    """``episodes`` per task, object counts in turn, from seeds disjoint from evaluation."""
    sim, planner, tasks = LocalSimClient(env), OraclePlanner(), all_tasks()
    for task_id in task_ids:
        for index in range(episodes):
            n = counts[index % len(counts)]
            runs: list[EpisodeRun] = []
            run_episode(
                tasks[task_id], planner, sim, n, split,
                episode_seed(task_id, n, index, seed, split), on_run=runs.append,
            )  # fmt: skip
            for run in runs:
                yield from examples_from_run(run)
