"""Closed-loop execution, PaLM-E's planning loop: the model picks the next step from the
current observation and the steps so far, the sim runs it, the physics says how it went.

A failed step stays in the history the model reads, so the next step is a re-plan from
the new state; a ``done`` that the physics does not confirm, or a run of failures, starts
the instruction again from the current scene. A sim or model host that stops answering
pauses the episode until its liveliness token is back. The person's cancel, the step
budget and ``done`` end it. Every step is judged by the sim's result, cross-checked with
the model's failure detection.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, TypeVar

from agents.compose import SubTask
from bus.assistant_messages import ExecutedStep
from bus.model_messages import StepReply
from bus.rpc import ServiceUnavailable
from bus.sim_messages import Observation, SkillResult
from tasks import world_view as W
from tasks.base import StepRecord
from tasks.langtable import SortGoal, sorted_into_corners
from tasks.planning import GraspGoal, PlaceGoal, StackGoal, at_place, constraint_holds, stacked
from tasks.runner import SkillRefused
from tasks.tidy import TidyGoal, tidied

MAX_REPLANS = 2  # fresh starts of one instruction after an unconfirmed done or failures
MAX_FAILURES_IN_A_ROW = 3
RESUME_WAIT_S = 120.0  # how long a paused episode waits for a service to come back
WAIT_POLL_S = 1.0
PICK_PREFIX = "pick "
T = TypeVar("T")


class SimPort(Protocol):
    def state(self) -> Observation: ...
    def skill(self, text: str) -> SkillResult: ...


class ModelPort(Protocol):
    def step(self, instruction: str, obs: Observation, steps: list[str]) -> StepReply: ...
    def answer(self, question: str, obs: Observation) -> str: ...


Emit = Callable[..., None]  # emit(kind, **event fields)
WaitFor = Callable[[str, float], bool]  # wait_for(role, timeout_s) -> alive again?
PARTS = {"model": "model host", "sim": "simulator", "profiles": "profiles service"}


class Stopped(Exception):
    """The episode cannot go on: a service stayed down, or the person cancelled."""


@dataclass
class EpisodeRecord:
    """What happened, for the summary and for "why did you do that?"."""

    subtasks: list[SubTask]
    initial: Observation
    final: Observation
    plan: list[str] = field(default_factory=list)  # every step the model chose
    executed: list[ExecutedStep] = field(default_factory=list)
    achieved: list[bool] = field(default_factory=list)  # per sub-task, on the physics
    replans: int = 0
    stopped: str = ""  # why it ended early: "cancelled", "budget", a service down

    @property
    def success(self) -> bool:
        return len(self.achieved) == len(self.subtasks) and all(self.achieved)


def achieved(
    task: SubTask, initial: Observation, record: list[StepRecord], now: Observation | None = None
) -> bool:
    """The sub-task's goal on the physical state ``now`` (default: after its last step), and
    its constraints throughout."""
    obs = now or (record[-1].observation if record else initial)
    goal = task.goal
    if isinstance(goal, GraspGoal):
        ok = W.held(obs) == goal.target
    elif isinstance(goal, StackGoal):
        ok = stacked(obs, goal.top, goal.bottom)
    elif isinstance(goal, PlaceGoal):
        ok = at_place(obs, goal.target, goal.region)
    elif isinstance(goal, TidyGoal):
        ok = tidied(obs, goal.placement)
    elif isinstance(goal, SortGoal):
        ok = sorted_into_corners(obs, goal.colors)
    else:
        raise TypeError(f"unknown goal {goal!r}")
    return ok and all(constraint_holds(c, initial, record) for c in task.constraints)


def call_waiting(
    role: str, job: Callable[[], T], emit: Emit, cancel: threading.Event, wait_for: WaitFor
) -> T:
    """Run a request; while its service is down, say so once and wait for its liveliness
    token (then try again), up to RESUME_WAIT_S. Raises Stopped when it stays down or the
    person cancels."""
    try:
        return job()
    except ServiceUnavailable as error:
        emit(
            "status",
            text=f"The {PARTS[role]} is not answering ({error}). I'll carry on when it's back.",
        )
    waited = 0.0
    while not cancel.is_set():
        if waited >= RESUME_WAIT_S:
            raise Stopped(f"the {PARTS[role]} is unavailable")
        if not wait_for(role, WAIT_POLL_S):
            waited += WAIT_POLL_S
            continue
        try:
            result = job()
        except ServiceUnavailable:
            waited += WAIT_POLL_S
            cancel.wait(WAIT_POLL_S)  # alive but not answering yet: still loading
            continue
        emit("status", text=f"The {PARTS[role]} is back; carrying on.")
        return result
    raise Stopped("cancelled")


class Executor:
    def __init__(
        self,
        sim: SimPort,
        model: ModelPort,
        emit: Emit,
        cancel: threading.Event,
        wait_for: WaitFor,
    ) -> None:
        self.sim, self.model, self.emit = sim, model, emit
        self.cancel = cancel
        self.wait_for = wait_for

    def _call(self, role: str, job: Callable[[], T]) -> T:
        return call_waiting(role, job, self.emit, self.cancel, self.wait_for)

    def run(self, subtasks: list[SubTask]) -> EpisodeRecord:
        initial = self._call("sim", self.sim.state)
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
        start = rec.final
        record: list[StepRecord] = []
        steps: list[str] = []  # what the model reads as "steps so far"
        failures = replans = used = 0
        seen_disturbances = start.disturbances
        self.emit("instruction", text=task.instruction, pending=pending)
        while True:
            if self.cancel.is_set():
                rec.stopped = "cancelled"
                return False
            if used >= task.budget:
                rec.stopped = "budget"
                return achieved(task, start, record, rec.final)
            # the live state, not the last skill's result: the world may have moved since
            obs = rec.final = self._call("sim", self.sim.state)
            if obs.disturbances > seen_disturbances:
                seen_disturbances = obs.disturbances
                self.emit("scene", observation=obs)
                self.emit(
                    "status", text="Something moved on the table; re-planning from what I see now."
                )
            reply = self._call(
                "model", lambda o=obs, s=list(steps): self.model.step(task.instruction, o, s)
            )
            if reply.done:
                if achieved(task, start, record, obs):
                    return True
                if replans >= MAX_REPLANS:
                    return False
                replans += 1
                rec.replans += 1
                steps = []
                self.emit(
                    "status",
                    text=f"The model said done, but the table does not show "
                    f'"{task.summary}" yet; re-planning.',
                )
                continue
            rec.plan.append(reply.step)
            self.emit("plan", plan=list(rec.plan))
            self.emit("step_started", step=reply.step)
            result = self._execute(reply.step, obs)
            record.append(StepRecord(reply.step, result.ok, result.reason, result.observation))
            rec.final = result.observation
            rec.executed.append(result.summary())
            self.emit("step_finished", step=reply.step, ok=result.ok, reason=result.reason)
            self.emit("scene", observation=rec.final)
            steps.append(reply.step)
            used += 1
            failures = 0 if result.ok else failures + 1
            if failures >= MAX_FAILURES_IN_A_ROW and replans < MAX_REPLANS:
                replans += 1
                rec.replans += 1
                failures = 0
                steps = []
                self.emit(
                    "status",
                    text="Several steps failed in a row; re-planning from the current scene.",
                )

    def _execute(self, step: str, before: Observation) -> _Result:
        try:
            result = self._call("sim", lambda: self.sim.skill(step))
        except SkillRefused as refused:
            return _Result(step, False, f"refused: {refused}", before)
        reason = result.reason
        if step.startswith(PICK_PREFIX):
            verdict = self._call(
                "model",
                lambda: self.model.answer(f"Was {step} successful?", result.observation),
            )
            said_ok = verdict.strip().lower().startswith("yes")
            if said_ok != result.ok:
                note = f'the model\'s failure detection said "{verdict}"'
                reason = f"{reason}; {note}" if reason else note
        return _Result(step, result.ok, reason, result.observation)


@dataclass
class _Result:
    step: str
    ok: bool
    reason: str
    observation: Observation

    def summary(self) -> ExecutedStep:
        return ExecutedStep(step=self.step, ok=self.ok, reason=self.reason)
