"""The assistant's executor on real MuJoCo physics, planned by the oracle standing in for the
model host: its events, a re-plan after a done the table does not show, and an outcome that
says what the table shows when the goal is not met."""

from __future__ import annotations

import re
import threading

import pytest

from agents.compose import Composition, SubTask
from agents.executor import Executor
from agents.explain import outcome
from bus.model_messages import StepReply
from bus.sim_messages import Observation, ResetRequest, Scene, SceneObject
from sim_host.env import TabletopEnv
from tasks import thresholds as T
from tasks import world_view as W
from tasks.base import Episode
from tasks.goals import PointGoal, RelativeGoal, StackGoal
from tasks.oracle import OraclePlanner
from tasks.prompts import DONE, point_text
from tasks.relations import target_point
from tasks.runner import LocalSimClient
from tasks.suites import all_tasks

STACK = all_tasks()["p2"]


class OracleModel:
    """The model host's two calls answered by the oracle for one goal; the first
    ``early_done`` steps asked are a premature done."""

    def __init__(self, goal: StackGoal, early_done: int = 0) -> None:
        scene = Scene(objects=[])
        self.episode = Episode("p2", 0, "test", scene, "", goal, T.STACK_STEP_BUDGET)
        self.early_done = early_done

    def step(self, instruction: str, obs: Observation, steps: list[str]) -> StepReply:
        if self.early_done:
            self.early_done -= 1
            return StepReply(step=DONE, done=True, model="oracle")
        step = OraclePlanner().next_step(STACK, self.episode, obs, [])
        return StepReply(step=step, done=step == DONE, model="oracle")

    def answer(self, question: str, obs: Observation) -> str:
        return "yes"


@pytest.fixture(scope="module")
def sim():
    env = TabletopEnv("executor-test")
    try:
        yield LocalSimClient(env)
    finally:
        env.close()


def _scene(sim) -> None:
    blocks = [
        SceneObject(kind="block", color="red", shape="cube", position=[0.1, 0.0]),
        SceneObject(kind="block", color="blue", shape="cube", position=[-0.1, 0.05]),
    ]
    sim.reset(ResetRequest(scene=Scene(objects=blocks)))


def _run(sim, model, task: SubTask):
    events: list[tuple[str, dict]] = []
    executor = Executor(
        sim, model, lambda kind, **f: events.append((kind, f)), threading.Event(),
        lambda role, timeout: True,
    )  # fmt: skip
    return executor.run([task]), events


def test_a_done_the_table_does_not_show_is_replanned_and_then_done(sim):
    _scene(sim)
    goal = StackGoal(1, 2)
    task = SubTask("Stack <obj_1> on <obj_2>.", goal, "stack red on blue", T.STACK_STEP_BUDGET)
    record, events = _run(sim, OracleModel(goal, early_done=1), task)
    assert record.success and record.replans == 1 and record.unmet == [""]
    statuses = [f["text"] for kind, f in events if kind == "status"]
    assert any("does not show" in s for s in statuses), statuses
    kinds = [kind for kind, _ in events]
    assert kinds[0] == "instruction" and "step_started" in kinds and "step_finished" in kinds
    assert goal.holds(sim.state())


def test_an_unmet_goal_is_explained_from_the_table(sim):
    _scene(sim)
    goal = StackGoal(1, 2)
    task = SubTask("Stack <obj_1> on <obj_2>.", goal, "stack red on blue", T.STACK_STEP_BUDGET)
    record, _ = _run(sim, OracleModel(goal, early_done=99), task)
    assert not record.success and record.executed == []
    assert record.unmet == ["<obj_1> is not on <obj_2>"]
    text = outcome(Composition([task]), record)
    assert "Not done: stack red on blue, as you asked (on the table: <obj_1> is not on" in text


def test_what_was_moved_out_of_the_way_is_said(sim):
    """The green cube covers the red one: the plan clears it first, and the outcome says it
    moved it, since no one asked for that."""
    blocks = [
        SceneObject(kind="block", color="red", shape="cube", position=[0.1, 0.0]),
        SceneObject(kind="block", color="blue", shape="cube", position=[-0.1, 0.05]),
        SceneObject(kind="block", color="green", shape="cube", position=[0.1, 0.0], on=0),
    ]
    sim.reset(ResetRequest(scene=Scene(objects=blocks)))
    goal = StackGoal(1, 2)
    task = SubTask("Stack <obj_1> on <obj_2>.", goal, "stack red on blue", T.STACK_STEP_BUDGET)
    record, _ = _run(sim, OracleModel(goal), task)
    assert record.success, record.unmet
    text = outcome(Composition([task]), record)
    assert "I also moved the big green cube (<obj_3>) on the way." in text, text
    assert "red" not in text.split("I also moved")[1], text  # asked for: not listed again


class PointFollower:
    """The model host answered by the oracle for the point the instruction itself names
    (`Put <obj_j> at [x, y].`): it goes where it is told, right or stale."""

    def step(self, instruction: str, obs: Observation, steps: list[str]) -> StepReply:
        target = int(re.search(r"<obj_(\d+)>", instruction).group(1))
        x, y = (float(v) for v in re.search(r"\[([^,]+), ([^\]]+)\]", instruction).groups())
        episode = Episode("l2", 0, "test", Scene(objects=[]), instruction,
                          PointGoal(target, (x, y)), T.PLACE_STEP_BUDGET)  # fmt: skip
        step = OraclePlanner().next_step(all_tasks()["l2"], episode, obs, [])
        return StepReply(step=step, done=step == DONE, model="oracle")

    def answer(self, question: str, obs: Observation) -> str:
        return "yes"


def test_a_relative_placement_is_aimed_at_where_its_anchor_stands_by_then(sim):
    """Moving the blue cube first, then "the red cube right of the blue one": the second
    instruction's point is computed again from the table after the first, so the red cube
    ends up right of where the blue cube now is, not of where it stood when asked."""
    blocks = [
        SceneObject(kind="block", color="red", shape="cube", position=[-0.25, -0.15]),
        SceneObject(kind="block", color="blue", shape="cube", position=[-0.1, 0.05]),
    ]
    obs = sim.reset(ResetRequest(scene=Scene(objects=blocks)))
    move_blue = SubTask(
        f"Put <obj_2> at {point_text([0.15, 0.15])}.", PointGoal(2, (0.15, 0.15)), "move blue",
        T.PLACE_STEP_BUDGET,
    )  # fmt: skip
    stale = target_point("right_of", W.by_id(obs, 1), W.by_id(obs, 2), obs)
    right_of_blue = SubTask(
        f"Put <obj_1> at {point_text(stale)}.", RelativeGoal(1, "right_of", 2),
        "put red right of blue", T.PLACE_STEP_BUDGET,
    )  # fmt: skip
    executor = Executor(sim, PointFollower(), lambda kind, **f: None, threading.Event(),
                        lambda role, timeout: True)  # fmt: skip
    record = executor.run([move_blue, right_of_blue])
    assert record.achieved == [True, True], record.unmet
    assert RelativeGoal(1, "right_of", 2).holds(record.final)
