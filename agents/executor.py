"""The assistant's side of the episode loop (tasks.episode, the one `tabletalk eval` runs):
the model host plans each step from the live observation, the sim runs it, under the
``default`` policy: a ``done`` the physics does not confirm, or a run of failures, starts the
instruction again from the current scene, and every pick is cross-checked with the model's
failure detection. Here the loop is wired to the bus: a sim or model host that stops
answering pauses the episode until its liveliness token is back, the person's cancel ends
it, and each step becomes an event for the chat.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, TypeVar

from agents.compose import SubTask, reaimed
from agents.waiting import Emit, Stopped, WaitFor, call_waiting
from bus.assistant_messages import ExecutedStep
from bus.model_messages import StepReply
from bus.sim_client import SkillRefused, WorldChanged
from bus.sim_messages import Observation, SkillResult
from tasks.base import StepRecord
from tasks.episode import (
    CANCELLED,
    DEFAULT,
    UNCONFIRMED_DONE,
    Policy,
    Watcher,
    run_instruction,
)
from tasks.prompts import DONE, failure_question

T = TypeVar("T")
WORLD_CHANGED = (
    "the simulator was reset or restarted, and its table is not the one this job was planned "
    "on; I stopped rather than act on a table I haven't looked at"
)


class SimPort(Protocol):
    def state(self) -> Observation: ...
    def skill(self, text: str, world: str = "") -> SkillResult: ...


class ModelPort(Protocol):
    def step(self, instruction: str, obs: Observation, steps: list[str]) -> StepReply: ...
    def answer(self, question: str, obs: Observation) -> str: ...


@dataclass
class EpisodeRecord:
    """What happened, for the summary and for "why did you do that?"."""

    subtasks: list[SubTask]
    initial: Observation
    final: Observation
    plan: list[str] = field(default_factory=list)  # every step the model chose
    executed: list[ExecutedStep] = field(default_factory=list)
    achieved: list[bool] = field(default_factory=list)  # per sub-task, on the physics
    unmet: list[str] = field(default_factory=list)  # per sub-task: what the table does not show
    replans: int = 0
    stopped: str = ""  # why it ended early: "cancelled", "budget", a service down

    @property
    def success(self) -> bool:
        return len(self.achieved) == len(self.subtasks) and all(self.achieved)


class Executor:
    def __init__(
        self,
        sim: SimPort,
        model: ModelPort,
        emit: Emit,
        cancel: threading.Event,
        wait_for: WaitFor,
        policy: Policy = DEFAULT,
    ) -> None:
        self.sim, self.model, self.emit = sim, model, emit
        self.cancel = cancel
        self.wait_for = wait_for
        self.policy = policy
        self.world = ""  # the table the running job started on (set by run)

    def call(self, role: str, job: Callable[[], T]) -> T:
        return call_waiting(role, job, self.emit, self.cancel, self.wait_for)

    def run(self, subtasks: list[SubTask]) -> EpisodeRecord:
        initial = self.call("sim", self.sim.state)
        self.world = initial.world  # a step on any other table is refused (WORLD_CHANGED)
        rec = EpisodeRecord(subtasks, initial, initial)
        try:
            for i, task in enumerate(subtasks):
                pending = [later.summary for later in subtasks[i + 1 :]]
                rec.achieved.append(self._run_one(task, rec, pending))
                if rec.stopped:
                    break
        except Stopped as stop:
            rec.stopped = str(stop)
        return rec

    def _run_one(self, task: SubTask, rec: EpisodeRecord, pending: list[str]) -> bool:
        aimed = reaimed(task, rec.final)
        if isinstance(aimed, str):
            rec.unmet.append(aimed)
            return False
        task = aimed
        self.emit("instruction", text=task.instruction, pending=pending)
        outcome = run_instruction(
            task.goal, task.constraints, task.budget, _Sim(self), _Planner(self, task.instruction),
            self.policy, rec.final, verify=self._verify, watcher=_Events(self, task, rec),
            cancelled=self.cancel.is_set, refused=(SkillRefused,),
        )  # fmt: skip
        rec.final = outcome.final
        rec.replans += outcome.replans
        rec.stopped = outcome.stopped
        rec.unmet.append(outcome.verdict.reason)
        return outcome.achieved and outcome.stopped != CANCELLED

    def _verify(self, step: str, obs: Observation) -> str:
        return self.call("model", lambda: self.model.answer(failure_question(step), obs))


class _Sim:
    """The sim as the episode loop's world, waiting out a sim that is down."""

    def __init__(self, executor: Executor) -> None:
        self.executor = executor

    def state(self) -> Observation:
        obs = self.executor.call("sim", self.executor.sim.state)
        if obs.world != self.executor.world:
            raise Stopped(WORLD_CHANGED)
        return obs

    def skill(self, text: str) -> SkillResult:
        world = self.executor.world
        try:
            return self.executor.call("sim", lambda: self.executor.sim.skill(text, world))
        except WorldChanged:
            raise Stopped(WORLD_CHANGED) from None


class _Planner:
    """The model host as the episode loop's planner for one instruction."""

    def __init__(self, executor: Executor, instruction: str) -> None:
        self.executor, self.instruction = executor, instruction

    def next_step(self, obs: Observation, history: list[StepRecord]) -> str:
        steps = [r.step for r in history]
        reply = self.executor.call(
            "model", lambda: self.executor.model.step(self.instruction, obs, steps)
        )
        return DONE if reply.done else reply.step


class _Events(Watcher):
    """The loop's progress as the assistant's events."""

    def __init__(self, executor: Executor, task: SubTask, rec: EpisodeRecord) -> None:
        self.emit, self.task, self.rec = executor.emit, task, rec

    def planned(self, step: str) -> None:
        self.rec.plan.append(step)
        self.emit("plan", plan=list(self.rec.plan))
        self.emit("step_started", step=step)

    def finished(self, record: StepRecord) -> None:
        self.rec.final = record.observation
        self.rec.executed.append(ExecutedStep(step=record.step, ok=record.ok, reason=record.reason))
        self.emit("step_finished", step=record.step, ok=record.ok, reason=record.reason)
        self.emit("scene", observation=record.observation)

    def moved(self, obs: Observation) -> None:
        self.rec.final = obs
        self.emit("scene", observation=obs)
        self.emit("status", text="Something moved on the table; re-planning from what I see now.")

    def replanning(self, why: str) -> None:
        if why == UNCONFIRMED_DONE:
            text = (
                f'The model said done, but the table does not show "{self.task.summary}" yet; '
                "re-planning."
            )
        else:
            text = "Several steps failed in a row; re-planning from the current scene."
        self.emit("status", text=text)
