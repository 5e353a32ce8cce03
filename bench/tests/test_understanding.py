"""`tabletalk bench understanding --json` at a tiny size through the real command line, with
the shipped model and the real encoder: the README's keys and sane figures. No wall-time
assertion."""

from __future__ import annotations

from agents.understanding.evaluate import people as held_out_people
from bench.tests.documented import assert_documented_keys
from bench.tests.test_json import _bench

KEYED = (
    "by_intent",
    "people_split/by_intent",
    "baseline_rules/by_intent",
    "baseline_rules/people_split/by_intent",
)
RATES = ("intent_accuracy", "request_exact_match", "request_exact_match_said")


def test_bench_understanding_json():
    report = _bench("understanding", "--messages", "40", "--timed", "12")
    assert_documented_keys("understanding", report, keyed_by_run=KEYED)
    assert report["n"] == 40 and report["timed"] == 12
    rules, people = report["baseline_rules"], report["people_split"]
    assert people["n"] == len(held_out_people()) and rules["people_split"]["n"] == people["n"]
    for scores in (report, people, rules, rules["people_split"]):
        for key in RATES:
            assert 0.0 <= scores[key] <= 1.0, (key, scores[key])
        assert sum(s["n"] for s in scores["by_intent"].values()) == scores["n"]
    assert 0.0 <= report["slot_exact_match"] <= 1.0
    assert people["slot_exact_match"] is None and rules["slot_exact_match"] is None
    assert 0 < report["p50_ms"] <= report["p99_ms"] and 0 < rules["p50_ms"] <= rules["p99_ms"]
    assert 0.0 <= report["fallback_rate"] <= 1.0 and 0.0 <= report["people_fallback_rate"] <= 1.0
