"""Skill reliability: random feasible pick / place / stack / push sequences, checked physically.

Every skill issued here is feasible the way an oracle planner would issue it (the object is
clear, the target is clear, ...). A skill counts as a success only if it reports ok *and*
the physical state afterwards agrees (held after pick, resting on the target after place, at
the region after a push). Covered picks are tried too and must fail.

    python -m sim_host.reliability --episodes 200
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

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


def run(
    episodes: int, seed: int = 0, household: bool = False, verbose: bool = False
) -> dict[str, Tally]:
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
            tallies["collateral"].add(False, 0.0, f"{note} moved {moved}")
        else:
            tallies["collateral"].add(True, 0.0, "")
        if verbose and not success:
            print("FAIL", note)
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


def report(tallies: dict[str, Tally]) -> str:
    lines = [
        f"{'skill':28s} {'n':>5s} {'success':>8s} {'mean ms':>8s} {'p95 ms':>7s} {'max ms':>7s}"
    ]
    total_ok = total = 0
    for kind, t in sorted(tallies.items()):
        n = t.ok + t.failed
        walls = sorted(t.wall) or [0.0]
        p95 = walls[min(len(walls) - 1, int(0.95 * len(walls)))]
        lines.append(
            f"{kind:28s} {n:5d} {100 * t.rate:7.2f}% {1000 * statistics.mean(walls):8.1f} "
            f"{1000 * p95:7.1f} {1000 * walls[-1]:7.1f}"
        )
        if kind != "collateral":
            total_ok, total = total_ok + t.ok, total + n
    lines.append(f"{'all skills':28s} {total:5d} {100 * total_ok / max(total, 1):7.2f}%")
    refused = sum(
        1
        for kind, t in tallies.items()
        if kind != "collateral"
        for note in t.failures
        if any(f"'{prefix}" in note for prefix in CAPACITY_REASONS)
    )
    physical = total - refused
    lines.append(
        f"{'excl. capacity refusals':28s} {physical:5d} "
        f"{100 * total_ok / max(physical, 1):7.2f}%  ({refused} 'full' / 'no room')"
    )
    for kind, t in sorted(tallies.items()):
        for note in t.failures[:10]:
            lines.append(f"  {kind}: {note}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--household", action="store_true", help="mix in household objects and receptacles"
    )
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    tallies = run(args.episodes, args.seed, args.household, args.verbose)
    print(report(tallies))
    print(f"{args.episodes} episodes in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
