"""A short reliability run: feasible pick / place / stack / push sequences checked physically.

The full measurement is ``tabletalk bench reliability --episodes 200``.
"""

from __future__ import annotations

from bench.reliability import COLLATERAL, measure

MIN_MANIPULATION_RATE = 0.99


def test_short_reliability_run() -> None:
    tallies = measure(episodes=8, seed=1)
    for kind in ("pick", "place on", "pick covered (must fail)"):
        assert tallies[kind].rate == 1.0, (kind, tallies[kind].failures)
    manipulation = [t for k, t in tallies.items() if not k.startswith(("push", COLLATERAL))]
    ok = sum(t.ok for t in manipulation)
    total = sum(t.ok + t.failed for t in manipulation)
    assert ok / total >= MIN_MANIPULATION_RATE
