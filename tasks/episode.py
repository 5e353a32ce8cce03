"""The one closed loop, PaLM-E's: the planner picks the next step from the observation and the
steps so far, the sim runs it, the physics says how it went, and the loop goes on until the
planner says ``done``, the goal's budget is spent or the caller stops it.

`tabletalk eval` (tasks.runner) and the assistant (agents.executor) both run this loop; what
differs between them is a :class:`Policy`: whether a ``done`` the goal does not show on the
table starts the instruction again, whether a run of failed steps does, whether every pick is
cross-checked with the planner's failure detection, and whether the live state is read before
each step (so a disturbance between steps is seen). ``strict`` is the loop the benchmark tables
were first measured with; ``default`` is the assistant's.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from bus.sim_messages import Observation, SkillResult
from tasks.base import StepRecord
from tasks.goals import Constraint, Goal, Verdict, judge
from tasks.prompts import DONE

PICK_PREFIX = "pick "
UNCONFIRMED_DONE = "unconfirmed done"  # why a re-plan started
FAILURES_IN_A_ROW = "failures in a row"
NOT_RUN = Verdict(False, "not run")
# why an episode ended before the plan said it was done: its own endings (a service that
# stayed down is agents.waiting.Stopped's), "" when it was not cut short
BUDGET, CANCELLED = "budget", "cancelled"
PLAN_ENDINGS = frozenset({"", BUDGET, CANCELLED})


@dataclass(frozen=True)
class Policy:
    """How one instruction is run closed loop."""

    name: str
    max_replans: int  # fresh starts of the instruction (steps so far cleared)
    replan_after_failures: int  # this many failed steps in a row start again (0: never)
    confirm_done: bool  # a "done" the goal does not show on the table is a re-plan
    cross_check: bool  # every pick is also judged by the planner's failure detection
    live_state: bool  # read the sim's state before each step, not the last step's result
    step_budget: int | None = None  # skills allowed; None: the goal's own budget

    def __post_init__(self) -> None:
        if self.max_replans < 0 or self.replan_after_failures < 0:
            raise ValueError(f"policy {self.name!r}: re-plan counts must be >= 0")
        if self.step_budget is not None and self.step_budget < 1:
            raise ValueError(f"policy {self.name!r}: step budget {self.step_budget} < 1")


STRICT = Policy(
    "strict", max_replans=0, replan_after_failures=0, confirm_done=False, cross_check=False,
    live_state=False,
)  # fmt: skip
DEFAULT = Policy(
    "default", max_replans=2, replan_after_failures=3, confirm_done=True, cross_check=True,
    live_state=True,
)  # fmt: skip
POLICIES: dict[str, Policy] = {p.name: p for p in (STRICT, DEFAULT)}


def policy_named(name: str) -> Policy:
    try:
        return POLICIES[name]
    except KeyError:
        raise ValueError(f"unknown policy {name!r}: choose from {', '.join(POLICIES)}") from None


class SkillRunner(Protocol):
    """The world side: runs a skill (raising for a malformed or refused one) and reports the
    current state."""

    def skill(self, text: str) -> SkillResult: ...
    def state(self) -> Observation: ...


class StepPlanner(Protocol):
    """The planner side, bound to one instruction."""

    def next_step(self, obs: Observation, history: list[StepRecord]) -> str: ...


class Watcher:
    """What the loop tells whoever follows it (the assistant's events); silent by default."""

    def planned(self, step: str) -> None: ...
    def finished(self, record: StepRecord) -> None: ...
    def moved(self, obs: Observation) -> None: ...  # the world changed between steps
    def replanning(self, why: str) -> None: ...  # UNCONFIRMED_DONE or FAILURES_IN_A_ROW


SILENT = Watcher()
# verify(step, observation after it) -> the planner's failure detection ("yes"/"no"), or None
Verify = Callable[[str, Observation], str | None]
# after_step(record so far) -> an observation that replaces the last step's (a disturbance)
AfterStep = Callable[[list[StepRecord]], Observation | None]


@dataclass
class Outcome:
    """One instruction's run: every step executed (and what the planner was shown), whether
    the goal holds at the end, and why it stopped."""

    initial: Observation
    final: Observation
    record: list[StepRecord] = field(default_factory=list)
    # what the planner saw and what it said: (observation, steps so far, step or "done")
    prompts: list[tuple[Observation, list[str], str]] = field(default_factory=list)
    verdict: Verdict = NOT_RUN
    replans: int = 0
    stopped: str = ""  # "" (done), BUDGET or CANCELLED

    @property
    def achieved(self) -> bool:
        return self.verdict.ok


def run_instruction(
    goal: Goal,
    constraints: Sequence[Constraint],
    budget: int,
    sim: SkillRunner,
    planner: StepPlanner,
    policy: Policy,
    initial: Observation,
    *,
    verify: Verify | None = None,
    after_step: AfterStep | None = None,
    watcher: Watcher = SILENT,
    cancelled: Callable[[], bool] = lambda: False,
    refused: tuple[type[Exception], ...] = (),
) -> Outcome:
    """Run one instruction from ``initial`` until done, the budget or a cancel. ``refused``
    are the exception types the sim raises for a step it will not run (they become failed
    steps whose reason says so)."""
    out = Outcome(initial, initial)
    history: list[StepRecord] = []  # what the planner reads as "steps so far"
    failures = 0
    seen_disturbances = initial.disturbances
    budget = policy.step_budget or budget

    def judged(now: Observation) -> Verdict:
        return judge(goal, constraints, [initial, *(r.observation for r in out.record), now])

    def start_again(why: str) -> bool:
        nonlocal failures
        if out.replans >= policy.max_replans:
            return False
        out.replans += 1
        failures = 0
        history.clear()
        watcher.replanning(why)
        return True

    while True:
        if cancelled():
            out.stopped = CANCELLED
            break
        if len(out.record) >= budget:
            out.stopped = BUDGET
            break
        obs = out.final
        if policy.live_state:
            obs = out.final = sim.state()
            if obs.disturbances > seen_disturbances:
                seen_disturbances = obs.disturbances
                watcher.moved(obs)
        step = planner.next_step(obs, list(history))
        out.prompts.append((obs, [r.step for r in history], step))
        if step == DONE:
            if not policy.confirm_done or judged(obs) or not start_again(UNCONFIRMED_DONE):
                break
            continue
        watcher.planned(step)
        try:
            result = sim.skill(step)
        except refused as why:
            record = StepRecord(step, False, f"refused: {why}", obs)
        else:
            record = StepRecord(step, result.ok, result.reason, result.observation)
            if policy.cross_check and verify is not None and step.startswith(PICK_PREFIX):
                record = _cross_checked(record, verify(step, record.observation))
        out.record.append(record)
        history.append(record)
        out.final = record.observation
        if after_step is not None and (moved := after_step(out.record)) is not None:
            record = StepRecord(record.step, record.ok, record.reason, moved)
            out.record[-1] = history[-1] = record
            out.final = moved
        watcher.finished(record)
        failures = 0 if record.ok else failures + 1
        if policy.replan_after_failures and failures >= policy.replan_after_failures:
            start_again(FAILURES_IN_A_ROW)
    out.verdict = judged(out.final)
    return out


def _cross_checked(record: StepRecord, verdict: str | None) -> StepRecord:
    """The physics decides; a failure detection that disagrees is noted in the reason."""
    if verdict is None:
        return record
    said_ok = verdict.strip().lower().startswith("yes")
    if said_ok == record.ok:
        return record
    note = f'the model\'s failure detection said "{verdict}"'
    reason = f"{record.reason}; {note}" if record.reason else note
    return StepRecord(record.step, record.ok, reason, record.observation)
