"""A short reliability run: feasible pick / place / stack / push sequences checked physically.

The full measurement is ``tabletalk bench reliability --episodes 200``.
"""

from __future__ import annotations

from bench.reliability import run


def test_short_reliability_run() -> None:
    tallies = run(episodes=12, seed=1)
    for kind in ("pick", "place on", "pick covered (must fail)"):
        assert tallies[kind].rate == 1.0, (kind, tallies[kind].failures)
    manipulation = [t for k, t in tallies.items() if not k.startswith(("push", "collateral"))]
    ok = sum(t.ok for t in manipulation)
    total = sum(t.ok + t.failed for t in manipulation)
    assert ok / total >= 0.99
