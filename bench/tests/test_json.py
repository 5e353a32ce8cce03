"""`tabletalk bench NAME --json` at tiny sizes, through the real command line: the keys are the
README's (bench/tests/documented.py) and the figures are sane. No test asserts on wall time.

`bench e2e` needs the whole stack: tests/test_assistant.py checks its keys the same way.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bench.tests.documented import assert_documented_keys

REPO = Path(__file__).resolve().parents[2]


def _bench(*args: str, timeout: float = 300.0) -> dict:
    result = subprocess.run(
        [sys.executable, "-m", "tabletalk", "bench", *args, "--json"],
        cwd=REPO, capture_output=True, text=True, timeout=timeout,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    return json.loads(result.stdout)


def test_the_key_check_names_a_missing_key():
    report = _documented_bus_report()
    del report["request_reply"]["p99_ms"]
    with pytest.raises(AssertionError, match=r"bus/request_reply: keys .* differ"):
        assert_documented_keys("bus", report)


def _documented_bus_report() -> dict:
    figures = {"messages_per_s": 1, "baseline_messages_per_s": 1, "ratio": 1, "messages": 1,
               "received": 1}  # fmt: skip
    return {
        "pubsub": {"64": dict(figures), "65536": dict(figures)},
        "request_reply": {"p50_ms": 1, "p99_ms": 1, "baseline_p50_ms": 1, "baseline_p99_ms": 1,
                          "ratio_p50": 1, "requests": 1},
    }  # fmt: skip


def test_bench_bus_json():
    report = _bench("bus", "--messages", "500", "--requests", "50")
    assert_documented_keys("bus", report)
    for figures in report["pubsub"].values():
        assert figures["received"] == figures["messages"]
        assert figures["messages_per_s"] > 0 and figures["baseline_messages_per_s"] > 0
        assert figures["ratio"] == pytest.approx(
            figures["messages_per_s"] / figures["baseline_messages_per_s"], rel=0.01
        )
    rr = report["request_reply"]
    assert rr["requests"] == 50 and 0 < rr["p50_ms"] <= rr["p99_ms"]
    assert rr["baseline_p50_ms"] > 0


def test_bench_sim_json():
    report = _bench("sim", "--episodes", "2")
    assert_documented_keys("sim", report)
    physics = report["physics_steps_per_s"]
    assert physics["value"] > 0 and physics["baseline"] > 0
    assert report["real_time_factor"] > 0
    episodes = report["oracle_episodes_per_min"]
    assert episodes["value"] > 0 and episodes["baseline"] > 0


def test_bench_model_json():
    report = _bench("model", "--requests", "8", "--clients", "1,4", "--threads", "1")
    assert_documented_keys("model", report, keyed_by_run=("throughput_rps",))
    for n in ("3", "8", "16"):
        latency = report["step_latency_ms"][n]
        assert 0 < latency["p50"] <= latency["p99"] and latency["n"] == 8
    assert report["step_latency_ms"]["16"]["objects_from_sim"] <= 16
    assert set(report["throughput_rps"]) == {"1", "4"}
    for figures in report["throughput_rps"].values():
        assert figures["batched"] > 0 and figures["unbatched"] > 0 and figures["wrong"] == 0
    assert report["batching_clients"] == 4
    assert report["batching_speedup_16"] == pytest.approx(
        report["throughput_rps"]["4"]["ratio"], rel=1e-6
    )
    assert report["params"] > 0 and report["checkpoint_bytes"] > 0
    assert len(report["checkpoint_sha256"]) == 12
    decode = report["decode_tokens_per_s"]
    assert decode["value"] > 0 and decode["baseline"] > 0
    assert report["peak_rss_bytes"] > 0 and report["service_peak_rss_bytes"] > 0
    assert report["torch_threads"] == 1


def test_bench_profiles_json():
    report = _bench("profiles", "--sizes", "10,20", "--queries", "5", "--scenarios", "4")
    assert_documented_keys("profiles", report, keyed_by_run=("retrieval",))
    assert set(report["retrieval"]) == {"10", "20"}
    assert report["extraction"]["messages"] > 0
    assert report["inference"]["scenarios"] == 4 and report["inference"]["split"] == "test"


def test_bench_reliability_json():
    report = _bench("reliability", "--episodes", "2", "--seed", "1")
    assert_documented_keys("reliability", report, keyed_by_run=("skills",))
    assert report["episodes"] == 2 and report["seed"] == 1
    skills = report["skills"]
    assert "pick" in skills and "collateral" in skills
    assert report["all_skills"]["n"] == sum(s["n"] for k, s in skills.items() if k != "collateral")


def test_bench_fleet_json():
    """Two robots on one model host and the replicas run, briefly: the real model stacks on
    every robot, the figures sit beside one robot's, and killing one of two model hosts
    fails no episode."""
    report = _bench("fleet", "--robots", "2", "--seconds", "4", "--threads", "1")
    assert_documented_keys("fleet", report, keyed_by_run=("robots",))
    assert set(report["robots"]) == {"2"}
    two = report["robots"]["2"]
    assert two["episodes"] > 0 and two["succeeded"] > 0 and two["step_p50_ms"] > 0
    assert two["model_batch_mean"] >= 1 and two["episodes_per_min_vs_one"] > 0
    replicas = report["replicas_2"]
    assert replicas["episodes"] > 0 and replicas["killed_one_failed_episodes"] == 0
    assert len(replicas["served"]) == 2
