"""The one episode loop on real MuJoCo physics: what each policy does with a planner that
says done too early, one whose steps keep failing, a failure detection that disagrees with
the physics, and a world that moves between steps."""

from __future__ import annotations

import pytest

from bus.sim_client import SkillRefused
from bus.sim_messages import Disturbance, Observation
from sim_host.env import TabletopEnv
from tasks.base import StepRecord
from tasks.episode import (
    DEFAULT,
    FAILURES_IN_A_ROW,
    STRICT,
    UNCONFIRMED_DONE,
    Watcher,
    policy_named,
    run_instruction,
)
from tasks.oracle import OraclePlanner
from tasks.prompts import DONE
from tasks.runner import LocalSimClient, start_episode
from tasks.suites import all_tasks

STACK = all_tasks()["p2"]


@pytest.fixture(scope="module")
def sim():
    env = TabletopEnv("episode-test")
    try:
        yield LocalSimClient(env)
    finally:
        env.close()


def _stack_episode(sim, seed: int = 7):
    return start_episode(STACK, sim, 4, "test", seed)


class Oracle:
    """The oracle for one episode, optionally claiming done before its first step."""

    def __init__(self, episode, early_done: int = 0) -> None:
        self.episode, self.early_done, self.asked = episode, early_done, 0

    def next_step(self, obs: Observation, history: list[StepRecord]) -> str:
        self.asked += 1
        if self.asked <= self.early_done:
            return DONE
        return OraclePlanner().next_step(STACK, self.episode, obs, history)


class Recorder(Watcher):
    def __init__(self) -> None:
        self.replans: list[str] = []
        self.moves = 0

    def replanning(self, why: str) -> None:
        self.replans.append(why)

    def moved(self, obs: Observation) -> None:
        self.moves += 1


def _run(sim, episode, obs, planner, policy, **kw):
    return run_instruction(
        episode.goal, episode.constraints, episode.step_budget, sim, planner, policy, obs,
        refused=(SkillRefused,), **kw,
    )  # fmt: skip


def test_strict_takes_an_early_done_and_default_does_not(sim):
    episode, obs = _stack_episode(sim)
    strict = _run(sim, episode, obs, Oracle(episode, early_done=1), STRICT)
    assert strict.record == [] and not strict.achieved
    assert strict.verdict.reason  # says what the table does not show

    episode, obs = _stack_episode(sim)
    watcher = Recorder()
    default = _run(sim, episode, obs, Oracle(episode, early_done=1), DEFAULT, watcher=watcher)
    assert default.achieved, default.verdict.reason
    assert default.replans == 1 and watcher.replans == [UNCONFIRMED_DONE]
    assert STACK.success(episode, obs, default.record)


def test_an_unconfirmed_done_ends_the_run_when_no_replans_are_left(sim):
    episode, obs = _stack_episode(sim)
    out = _run(sim, episode, obs, Oracle(episode, early_done=DEFAULT.max_replans + 1), DEFAULT)
    assert out.replans == DEFAULT.max_replans and out.record == [] and not out.achieved


class Refusing:
    """Names an object the scene does not have: every step is refused by the sim."""

    def next_step(self, obs: Observation, history: list[StepRecord]) -> str:
        return "pick <obj_99>"


def test_failures_in_a_row_start_again_under_default_only(sim):
    episode, obs = _stack_episode(sim)
    strict = _run(sim, episode, obs, Refusing(), STRICT)
    assert strict.replans == 0 and len(strict.record) == episode.step_budget
    assert strict.stopped == "budget" and strict.record[0].reason.startswith("refused: ")

    watcher = Recorder()
    default = _run(sim, episode, obs, Refusing(), DEFAULT, watcher=watcher)
    assert default.replans == DEFAULT.max_replans
    assert watcher.replans == [FAILURES_IN_A_ROW] * DEFAULT.max_replans
    assert len(default.record) == episode.step_budget and not default.achieved


def test_a_disagreeing_failure_detection_is_noted_not_obeyed(sim):
    episode, obs = _stack_episode(sim)
    out = _run(sim, episode, obs, Oracle(episode), DEFAULT, verify=lambda step, o: "no")
    picks = [r for r in out.record if r.step.startswith("pick ")]
    assert out.achieved and picks
    assert all(r.ok and "failure detection said" in r.reason for r in picks)
    places = [r for r in out.record if r.step.startswith("place ")]
    assert all("failure detection" not in r.reason for r in places)


def test_default_reads_the_live_state_and_sees_a_disturbance(sim):
    episode, obs = _stack_episode(sim, seed=11)
    planner, watcher = Oracle(episode), Recorder()

    def after_step(record: list[StepRecord]) -> None:
        if len(record) == 1:  # moved by hand, outside the loop: only a live read sees it
            loose = [o for o in record[-1].observation.objects if not o.in_gripper]
            sim.disturb(Disturbance(object=loose[0].id, kind="move", to=[0.25, -0.15]))

    out = _run(sim, episode, obs, planner, DEFAULT, watcher=watcher, after_step=after_step)
    assert watcher.moves == 1 and out.achieved, out.verdict.reason


def test_policies_by_name():
    assert policy_named("strict") is STRICT and policy_named("default") is DEFAULT
    with pytest.raises(ValueError, match="unknown policy 'eager'"):
        policy_named("eager")
