"""Skill reliability: random feasible pick / place / stack / push sequences, checked physically.

Every skill issued here is feasible the way an oracle planner would issue it (the object is
clear, the target is clear, ...). A skill counts as a success only if it reports ok *and*
the physical state afterwards agrees (held after pick, resting on the target after place, at
the region after a push). Covered picks are tried too and must fail.

    tabletalk bench reliability --episodes 200

There is no baseline to put beside these figures: every skill issued is one that should
succeed (or, for covered picks, fail), so the target is 100%.
"""

from __future__ import annotations

import statistics
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field

import msgspec
import numpy as np

from bench.harness import Progress, Row, percentiles
from bus.sim_messages import Observation
from sim_host.env import TabletopEnv
from sim_host.regions import REGION_POINTS

MAX_STACK = 3  # never stack higher than this many objects
STEPS_PER_EPISODE = 6
COLLATERAL_MOVE = 0.01  # an uninvolved object moving this much counts as collateral damage
REGION_HIT = 0.08  # a place/push at a region must end this close to the region point
PUSH_EPISODE_EVERY = 4  # every 4th episode is a push episode, the rest pick / place / stack
CAPACITY_REASONS = ("full:", "no room")  # refusals for lack of room, not physics failures
PUSH_ROOM = 0.04  # only objects with this much free room around them are pushed
FAILURES_LISTED = 10  # failure notes kept per skill kind in the report
COLLATERAL = "collateral"  # the tally of skills that moved an object they did not involve


@dataclass(frozen=True)
class ReliabilityConfig:
    episodes: int = 200
    seed: int = 0
    household: bool = False  # mix in household objects and receptacles
    verbose: bool = False  # print each failure as it happens

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise ValueError(f"bad episodes {self.episodes}: must be at least 1")


class SkillFigures(msgspec.Struct):
    n: int
    ok: int
    success_rate: float
    mean_ms: float
    p95_ms: float
    max_ms: float
    failures: list[str]  # the first FAILURES_LISTED


class Overall(msgspec.Struct):
    n: int
    ok: int
    success_rate: float


class ReliabilityBench(msgspec.Struct):
    episodes: int
    seed: int
    household: bool
    skills: dict[str, SkillFigures]  # skill kind (and "collateral") -> figures
    all_skills: Overall  # every skill but "collateral"
    excluding_capacity_refusals: Overall  # the same, less refusals for lack of room
    capacity_refusals: int
    wall_s: float


@dataclass
class Tally:
    ok: int = 0
    failed: int = 0
    wall: list[float] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)

    def add(self, success: bool, wall: float, note: str) -> None:
        self.wall.append(wall)
        if success:
            self.ok += 1
        else:
            self.failed += 1
            self.failures.append(note)

    @property
    def rate(self) -> float:
        total = self.ok + self.failed
        return self.ok / total if total else 1.0


def _by_id(obs: Observation) -> dict[int, object]:
    return {o.id: o for o in obs.objects}


def _clear(obs: Observation) -> list[int]:
    """Objects nothing rests on, not receptacles."""
    below = {o.resting_on for o in obs.objects if o.resting_on is not None}
    return [o.id for o in obs.objects if o.id not in below and o.kind != "receptacle"]


def _height(obs: Observation, obj: int) -> int:
    by = {o.id: o for o in obs.objects}
    n, cur = 1, by[obj].resting_on
    while cur is not None:
        n, cur = n + 1, by[cur].resting_on
    return n


def _rests_in(obs: Observation, obj: int, receptacle: int) -> bool:
    """Whether ``obj`` rests (directly or on a pile) in ``receptacle``."""
    by = {o.id: o for o in obs.objects}
    cur = by[obj].resting_on
    while cur is not None:
        if cur == receptacle:
            return True
        cur = by[cur].resting_on
    return False


def _room(obs: Observation, obj: int) -> float:
    """Free distance between ``obj``'s bounding circle and its nearest neighbour's."""
    by = {o.id: o for o in obs.objects}
    me = by[obj]
    gaps = [
        float(np.hypot(*np.subtract(o.position[:2], me.position[:2])))
        - float(np.hypot(*o.half_extents[:2]))
        - float(np.hypot(*me.half_extents[:2]))
        for o in obs.objects
        if o.id != obj
    ]
    return min(gaps, default=1.0)


def _moved(before: Observation, after: Observation, involved: Sequence[int]) -> list[int]:
    a = _by_id(after)
    out = []
    for o in before.objects:
        if o.id in involved:
            continue
        if np.linalg.norm(np.subtract(a[o.id].position, o.position)) > COLLATERAL_MOVE:  # type: ignore[attr-defined]
            out.append(o.id)
    return out


def measure(
    episodes: int, seed: int = 0, household: bool = False, progress: Progress | None = None
) -> dict[str, Tally]:
    """Every skill's tally over ``episodes`` random episodes; ``progress`` hears each failure."""
    rng = np.random.default_rng(seed)
    env = TabletopEnv()
    tallies: dict[str, Tally] = defaultdict(Tally)
    regions = list(REGION_POINTS)

    def do(kind: str, text: str, check, involved: Sequence[int]) -> bool:
        before = env.observe()
        t0 = time.perf_counter()
        result = env.do(text)
        wall = time.perf_counter() - t0
        obs = result.observation
        physical = check(obs)
        moved = _moved(before, obs, involved)
        success = (result.ok != kind.endswith("(must fail)")) and physical
        note = f"ep {episode}: {text}: ok={result.ok} {result.reason!r} physical={physical}"
        tallies[kind].add(success, wall, note)
        if moved:
            tallies[COLLATERAL].add(False, 0.0, f"{note} moved {moved}")
        else:
            tallies[COLLATERAL].add(True, 0.0, "")
        if progress and not success:
            progress(f"FAIL {note}")
        return success

    for episode in range(episodes):
        n = int(rng.integers(3, 9))
        n_household = int(rng.integers(0, 3)) if household else 0
        n_receptacles = int(rng.integers(0, 2)) if household else 0
        env.reset(
            seed=seed * 100_000 + episode,
            n_objects=n,
            n_household=n_household,
            n_receptacles=n_receptacles,
        )
        pushing = episode % PUSH_EPISODE_EVERY == PUSH_EPISODE_EVERY - 1
        for _ in range(STEPS_PER_EPISODE):
            obs = env.observe()
            clear = [k for k in _clear(obs) if not _by_id(obs)[k].in_gripper]  # type: ignore[attr-defined]
            if pushing:
                free = [
                    k
                    for k in clear
                    if _by_id(obs)[k].resting_on is None and _room(obs, k) >= PUSH_ROOM
                ]
                if not free:
                    break
                obj = int(rng.choice(free))
                others = [k for k in clear if k != obj and _by_id(obs)[k].resting_on is None]
                if others and rng.random() < 0.5:
                    target = int(rng.choice(others))
                    do(
                        "push to object",
                        f"push <obj_{obj}> to <obj_{target}>",
                        lambda o: True,
                        [obj, target],
                    )
                else:
                    region = str(rng.choice(regions))
                    point = REGION_POINTS[region]
                    do(
                        "push to region",
                        f"push <obj_{obj}> to {region}",
                        lambda o, obj=obj, p=point: (
                            np.hypot(*(np.subtract(_by_id(o)[obj].position[:2], p))) < REGION_HIT
                        ),
                        [obj],
                    )
                continue
            covered = [o.id for o in obs.objects if o.id not in clear and o.kind != "receptacle"]
            if covered and rng.random() < 0.15:
                obj = int(rng.choice(covered))
                do(
                    "pick covered (must fail)",
                    f"pick <obj_{obj}>",
                    lambda o, obj=obj: not _by_id(o)[obj].in_gripper,
                    [obj],
                )
                continue
            # as a tidy/stack oracle would: nothing is taken back out of a receptacle
            clear = [
                k
                for k in clear
                if not any(_rests_in(obs, k, r.id) for r in obs.objects if r.kind == "receptacle")
            ]
            if not clear:
                break
            obj = int(rng.choice(clear))
            below = _by_id(obs)[obj].resting_on  # type: ignore[attr-defined]
            if not do(
                "pick",
                f"pick <obj_{obj}>",
                lambda o, obj=obj: _by_id(o)[obj].in_gripper,
                [obj, *([below] if below else [])],
            ):
                continue
            obs = env.observe()
            targets = [
                k for k in _clear(obs)
                if k != obj and _height(obs, k) < MAX_STACK
                and _by_id(obs)[k].kind == "block" and _by_id(obs)[obj].kind == "block"  # type: ignore[attr-defined]
                and not any(_rests_in(obs, k, r.id) for r in obs.objects if r.kind == "receptacle")
            ]  # fmt: skip
            receptacles = [o.id for o in obs.objects if o.kind == "receptacle"]
            r = rng.random()
            if receptacles and r < 0.25:
                rec = int(rng.choice(receptacles))
                do(
                    "place in",
                    f"place <obj_{obj}> in <obj_{rec}>",
                    lambda o, obj=obj, rec=rec: _rests_in(o, obj, rec),
                    [obj, rec],
                )
            elif targets and r < 0.7:
                target = int(rng.choice(targets))
                do(
                    "place on",
                    f"place <obj_{obj}> on <obj_{target}>",
                    lambda o, obj=obj, t=target: _by_id(o)[obj].resting_on == t,
                    [obj, target],
                )
            elif r < 0.85:
                region = str(rng.choice(regions))
                do(
                    "place at",
                    f"place <obj_{obj}> at {region}",
                    lambda o, obj=obj: (
                        _by_id(o)[obj].resting_on is None and not _by_id(o)[obj].in_gripper
                    ),
                    [obj],
                )
            else:
                do(
                    "place on table",
                    f"place <obj_{obj}> on the table",
                    lambda o, obj=obj: (
                        _by_id(o)[obj].resting_on is None and not _by_id(o)[obj].in_gripper
                    ),
                    [obj],
                )
            if env.observe().gripper.holding is not None:  # failed place: put it down anywhere
                env.do(f"place <obj_{obj}> on the table")
    return tallies


def _figures(t: Tally) -> SkillFigures:
    walls = t.wall or [0.0]
    (p95,) = percentiles(walls, 0.95)
    return SkillFigures(
        n=t.ok + t.failed, ok=t.ok, success_rate=t.rate, mean_ms=1000 * statistics.mean(walls),
        p95_ms=1000 * p95, max_ms=1000 * max(walls), failures=t.failures[:FAILURES_LISTED],
    )  # fmt: skip


def _capacity_refusal(note: str) -> bool:
    return any(f"'{prefix}" in note for prefix in CAPACITY_REASONS)


def summarise(
    tallies: dict[str, Tally], config: ReliabilityConfig, wall_s: float
) -> ReliabilityBench:
    skills = {kind: tallies[kind] for kind in sorted(tallies) if kind != COLLATERAL}
    ok = sum(t.ok for t in skills.values())
    n = sum(t.ok + t.failed for t in skills.values())
    refused = sum(_capacity_refusal(note) for t in skills.values() for note in t.failures)
    physical = n - refused
    return ReliabilityBench(
        episodes=config.episodes, seed=config.seed, household=config.household,
        skills={kind: _figures(t) for kind, t in sorted(tallies.items())},
        all_skills=Overall(n, ok, ok / n if n else 1.0),
        excluding_capacity_refusals=Overall(physical, ok, ok / physical if physical else 1.0),
        capacity_refusals=refused, wall_s=wall_s,
    )  # fmt: skip


def run(config: ReliabilityConfig, progress: Progress) -> ReliabilityBench:
    progress(f"{config.episodes} episodes (seed {config.seed}) ...")
    start = time.perf_counter()
    tallies = measure(
        config.episodes, config.seed, config.household, progress if config.verbose else None
    )
    return summarise(tallies, config, time.perf_counter() - start)


def rows(b: ReliabilityBench) -> list[Row | str]:
    out: list[Row | str] = []
    for kind, f in b.skills.items():
        note = f"n={f.n}; ms mean {f.mean_ms:.1f}, p95 {f.p95_ms:.1f}, max {f.max_ms:.1f}"
        out.append(Row(f"{kind} success %", 100 * f.success_rate, note=note))
    a, x = b.all_skills, b.excluding_capacity_refusals
    out.append(Row("all skills success %", 100 * a.success_rate, note=f"n={a.n}"))
    out.append(
        Row("excl. capacity refusals success %", 100 * x.success_rate,
            note=f"n={x.n} ({b.capacity_refusals} 'full' / 'no room')")
    )  # fmt: skip
    out.append(f"{b.episodes} episodes in {b.wall_s:.1f} s")
    out += [f"  {kind}: {note}" for kind, f in b.skills.items() for note in f.failures]
    return out
