"""`tabletalk bench e2e`: the whole stack, from a typed message to the physics.

A private graph (router, sim, model host, profiles on a throw-away database, assistant) runs
scripted conversations of four kinds: stack two blocks, put a block in a corner, state a
placement preference and then use it, and sort blocks into corners. Each is judged on the
sim's own final state. Figures, each next to a baseline from the same run:

- message → first skill dispatched (the ``step_started`` event), p50/p99, against the bare
  round trips the assistant cannot avoid before it (sim state + one model step);
- whole-episode wall time for stacking and sorting, against the time inside the skills;
- success over the conversations, against the same instructions executed directly
  (agents.executor on the instruction the assistant composed: no dialogue, no profile).
"""

from __future__ import annotations

import random
import re
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import msgspec

from agents.compose import SubTask
from agents.executor import Executor
from bench.harness import Progress, Row, median, percentiles
from bus.assistant_messages import AssistantEvent
from bus.chat import ChatClient
from bus.liveliness import LiveService
from bus.model_client import ModelClient
from bus.sim_client import SceneRefused, SimClient
from bus.sim_messages import Observation, ResetRequest, Scene, SceneObject
from tabletalk.local_graph import LocalGraph
from tasks import thresholds as T
from tasks import world_view as W
from tasks.goals import CORNERS, Goal, PlaceGoal, SortGoal, StackGoal
from tasks.planning import PLACES

FIRST_SKILL_AIM_MS = 300.0
TURN_TIMEOUT_S = 240.0
KINDS = ("stack", "place", "preference", "sort")
COLORS = ("red", "green", "blue", "yellow", "white", "black", "purple", "orange")
ROBOT = "bench"
BASELINE_ROUND_TRIPS = 50
MAX_RESAMPLES = 60
ROLES_TIMEOUT_S = 90.0  # model host, profiles service and assistant all up within this


@dataclass(frozen=True)
class E2EBenchConfig:
    conversations: int = 50  # scripted, the kinds in turn
    threads: int = 1  # torch threads in the model host

    def __post_init__(self) -> None:
        if self.conversations < 1:
            raise ValueError(f"bad conversations {self.conversations}: must be at least 1")
        if self.threads < 0:
            raise ValueError(f"bad thread count {self.threads}: must be >= 0 (0: torch's default)")


class Percentiles(msgspec.Struct):
    p50: float
    p99: float
    n: int


class EpisodeTime(msgspec.Struct):
    wall_s: float  # median, message sent → turn done
    in_skills_s: float  # median time between step_started and step_finished (the motion)
    n: int


class Conversation(msgspec.Struct):
    kind: str
    messages: list[str]
    success: bool  # judged on the sim's final state
    direct_success: bool  # the composed instruction run by the executor directly
    first_skill_ms: float | None
    wall_s: float
    in_skills_s: float
    reply: str


class E2EBench(msgspec.Struct):
    conversations: int
    first_skill_ms: Percentiles
    first_skill_baseline_ms: Percentiles  # sim state + one model step, straight from here
    first_skill_aim_ms: float
    episode_s: dict[str, EpisodeTime]  # "stack" | "sort"
    success_rate: float
    success_by_kind: dict[str, float]
    direct_success_rate: float  # baseline: the same instructions without the assistant
    details: list[Conversation]


def _scene(rng: random.Random, kind: str) -> tuple[Scene, list[str]]:
    if kind == "sort":
        colors = rng.sample(COLORS, 2)
        chosen = [colors[0], colors[0], colors[1], colors[1]]
        shapes = ("cube", "cylinder")
    else:
        chosen = rng.sample(COLORS, rng.randint(3, 5))
        shapes = ("cube", "cylinder", "triangle", "bar")
    objects, spots = [], []
    while len(spots) < len(chosen):
        p = (rng.uniform(-0.22, 0.22), rng.uniform(-0.12, 0.12))
        if all((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 > 0.1**2 for q in spots):
            spots.append(p)
    for color, (x, y) in zip(chosen, spots, strict=True):
        objects.append(
            SceneObject(
                kind="block", color=color, shape=rng.choice(shapes), size="large", position=[x, y]
            )
        )
    return Scene(objects=objects), chosen


def _placed_scene(sim: SimClient, rng: random.Random, kind: str) -> tuple[Scene, list[str]]:
    """A sampled scene the sim accepts (it refuses overlaps: draw again)."""
    for _ in range(MAX_RESAMPLES):
        scene, colors = _scene(rng, kind)
        try:
            sim.reset(ResetRequest(scene=scene))
        except SceneRefused:
            continue
        return scene, colors
    raise RuntimeError(f"no {kind} scene fitted the table in {MAX_RESAMPLES} draws")


def _script(rng: random.Random, kind: str, colors: list[str]) -> tuple[list[str], Callable]:
    """The messages of one conversation and the check of its final state."""
    if kind == "stack":
        a, b = rng.sample(colors, 2)
        return [f"put the {a} block on the {b} one"], lambda o: StackGoal(
            _id(o, a), _id(o, b)
        ).holds(o)
    if kind == "sort":
        return ["sort the blocks by colour into corners"], SortGoal(sorted(set(colors))).holds
    c, corner = rng.choice(colors), rng.choice(CORNERS)
    if kind == "place":
        return [f"put the {c} block in the {PLACES[corner]}"], lambda o: PlaceGoal(
            _id(o, c), corner
        ).holds(o)
    return [f"I like {c} things in the {PLACES[corner]}", f"put the {c} block where I like it"], (
        lambda o: PlaceGoal(_id(o, c), corner).holds(o)
    )


def _id(obs: Observation, color: str) -> int:
    return next(o.id for o in obs.objects if o.color == color and o.kind == "block")


def _goal_of(instruction: str, obs: Observation) -> Goal:
    """The executor baseline needs a SubTask; rebuild it from the composed instruction."""
    ids = [int(x) for x in re.findall(r"<obj_(\d+)>", instruction)]
    if instruction.startswith("Stack") and len(ids) == 2:
        return StackGoal(ids[0], ids[1])
    if instruction.startswith("Put") and ids:
        region = next(r for r, words in PLACES.items() if words in instruction)
        return PlaceGoal(ids[0], region)
    return SortGoal(sorted({o.color for o in W.blocks(obs)}))


def _budget(goal: Goal, obs: Observation) -> int:
    """The assistant's own step budgets (agents.compose), so both runs get as many steps."""
    if goal.family == StackGoal.family:
        return T.STACK_STEP_BUDGET
    if goal.family == PlaceGoal.family:
        return T.PLACE_STEP_BUDGET
    return T.SORT_STEP_BUDGET_PER_BLOCK * len(W.blocks(obs))


def _summary(values: list[float]) -> Percentiles:
    """p50/p99 of ``values``; all zero when there are none (no skill was ever started)."""
    if not values:
        return Percentiles(0.0, 0.0, 0)
    p50, p99 = percentiles(values, 0.5, 0.99)
    return Percentiles(p50, p99, len(values))


def run(config: E2EBenchConfig, progress: Progress) -> E2EBench:
    conversations, threads = config.conversations, config.threads
    db = Path(tempfile.mkdtemp(prefix="tabletalk-bench-e2e-")) / "profiles.db"
    services = [
        ["sim", "--robot", ROBOT, "--publish-hz", "0", "--camera-hz", "0"],
        ["model", "--threads", str(threads)],
        ["profiles", "--db", str(db)],
        ["assistant"],
    ]
    expect = [LiveService("sim", ROBOT)]
    progress("starting router, sim, model host, profiles and assistant ...")
    with LocalGraph(services, expect) as graph:
        session = graph.session
        _wait_roles(graph, {"model", "profiles", "assistant"})
        sim = SimClient(session, ROBOT)
        model = ModelClient(session)
        baseline = _baseline(sim, model)
        rng = random.Random(0)
        details: list[Conversation] = []
        for i in range(conversations):
            kind = KINDS[i % len(KINDS)]
            scene, colors = _placed_scene(sim, rng, kind)
            messages, check = _script(rng, kind, colors)
            details.append(_converse(session, sim, model, i, kind, scene, messages, check))
            c = details[-1]
            progress(
                f"[{i + 1}/{conversations}] {kind:<10} {'ok ' if c.success else 'FAIL'} "
                f"direct {'ok ' if c.direct_success else 'FAIL'}  {c.wall_s:.2f} s"
            )
    firsts = [c.first_skill_ms for c in details if c.first_skill_ms is not None]
    by_kind = {k: [c for c in details if c.kind == k] for k in KINDS}
    return E2EBench(
        conversations=len(details),
        first_skill_ms=_summary(firsts),
        first_skill_baseline_ms=baseline,
        first_skill_aim_ms=FIRST_SKILL_AIM_MS,
        episode_s={
            k: EpisodeTime(
                median(c.wall_s for c in by_kind[k]),
                median(c.in_skills_s for c in by_kind[k]),
                len(by_kind[k]),
            )
            for k in ("stack", "sort")
            if by_kind[k]
        },
        success_rate=sum(c.success for c in details) / len(details),
        success_by_kind={k: sum(c.success for c in v) / len(v) for k, v in by_kind.items() if v},
        direct_success_rate=sum(c.direct_success for c in details) / len(details),
        details=details,
    )


def _wait_roles(graph: LocalGraph, roles: set[str]) -> None:
    from bus.liveliness import list_alive

    deadline = time.monotonic() + ROLES_TIMEOUT_S
    while not roles <= {s.role for s in list_alive(graph.session)}:
        if time.monotonic() > deadline:
            raise RuntimeError(f"services did not come up: {sorted(roles)}")
        time.sleep(0.2)


def _baseline(sim: SimClient, model: ModelClient) -> Percentiles:
    sim.reset(ResetRequest(seed=0, objects=4))
    times = []
    for _ in range(BASELINE_ROUND_TRIPS):
        start = time.perf_counter()
        obs = sim.state()
        model.step("Stack <obj_1> on <obj_2>.", obs, [])
        times.append((time.perf_counter() - start) * 1000)
    return _summary(times)


def _converse(session, sim, model, i, kind, scene, messages, check) -> Conversation:
    """One conversation on the scene the sim holds now (``scene``, just reset)."""
    events: list[tuple[float, AssistantEvent]] = []
    lock = threading.Lock()

    def record(event: AssistantEvent) -> None:
        with lock:
            events.append((time.perf_counter(), event))

    with ChatClient(session, f"bench-{i}", ROBOT) as chat:
        for message in messages[:-1]:
            chat.ask(message, TURN_TIMEOUT_S)
        sent = time.perf_counter()
        summary = chat.ask(messages[-1], TURN_TIMEOUT_S, record)
        wall = time.perf_counter() - sent
    final = sim.state()
    success = bool(check(final))
    starts = [t for t, e in events if e.kind == "step_started"]
    first = (starts[0] - sent) * 1000 if starts else None
    at = {e.seq: e for _, e in events}
    in_skills = 0.0
    for seq, e in at.items():
        if e.kind == "step_started" and seq + 1 in at and at[seq + 1].kind == "step_finished":
            in_skills += at[seq + 1].at - e.at
    direct = False
    if summary.instruction:
        obs = sim.reset(ResetRequest(scene=scene))
        tasks = [
            SubTask(text, goal, text, _budget(goal, obs))
            for text in summary.instruction.split("; ")
            for goal in [_goal_of(text, obs)]
        ]
        ex = Executor(sim, model, lambda *a, **k: None, threading.Event(), lambda r, t: False)
        rec = ex.run(tasks)
        direct = bool(check(rec.final))
    return Conversation(kind, messages, success, direct, first, wall, in_skills, summary.reply)


def rows(b: E2EBench) -> list[Row]:
    f, base = b.first_skill_ms, b.first_skill_baseline_ms
    out = [
        Row("message → first skill p50 ms", f.p50, base.p50,
            note=f"(sim state + 1 model step; aim {b.first_skill_aim_ms:g})", digits=1),
        Row("message → first skill p99 ms", f.p99, base.p99, digits=1),
    ]  # fmt: skip
    for kind, t in b.episode_s.items():
        out.append(
            Row(f"episode wall s, {kind} (median)", t.wall_s, t.in_skills_s,
                note=f"(time inside skills; n={t.n})")
        )  # fmt: skip
    out.append(
        Row(f"success over {b.conversations} conversations", b.success_rate,
            b.direct_success_rate, note="(same instructions, no assistant)")
    )  # fmt: skip
    out += [Row(f"  success, {kind}", rate) for kind, rate in b.success_by_kind.items()]
    return out
