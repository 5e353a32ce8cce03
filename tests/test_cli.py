"""The command line as a user meets it: --help everywhere, clear errors, stable --json."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.conftest import REPO

HELP_COMMANDS = [
    [], ["router"], ["up"], ["doctor"], ["bench"], ["bench", "bus"], ["bench", "sim"], ["sim"],
    ["sim", "reset"], ["sim", "state"], ["sim", "do"], ["eval"], ["train"], ["model"],
    ["bench", "model"],
]  # fmt: skip


def _tabletalk(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "tabletalk", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.parametrize("command", HELP_COMMANDS, ids=lambda c: " ".join(c) or "tabletalk")
def test_every_command_has_help(command):
    result = _tabletalk(*command, "--help")
    assert result.returncode == 0
    assert "usage: tabletalk" in result.stdout


def test_bad_router_endpoint_is_a_clear_error():
    result = _tabletalk("--router", "localhost:7447", "doctor")
    assert result.returncode != 0
    assert "bad Zenoh endpoint 'localhost:7447'" in result.stderr
    assert "Traceback" not in result.stderr


def test_unknown_command_is_refused():
    result = _tabletalk("fly")
    assert result.returncode == 2 and "invalid choice: 'fly'" in result.stderr


def test_bench_bus_json_shape():
    result = _tabletalk("bench", "bus", "--json", "--messages", "500", "--requests", "50")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    for size in ("64", "65536"):
        figures = report["pubsub"][size]
        assert figures["received"] == figures["messages"]
        assert figures["messages_per_s"] > 0 and figures["baseline_messages_per_s"] > 0
        assert figures["ratio"] == pytest.approx(
            figures["messages_per_s"] / figures["baseline_messages_per_s"], rel=0.01
        )
    rr = report["request_reply"]
    assert rr["requests"] == 50 and 0 < rr["p50_ms"] <= rr["p99_ms"]
    assert rr["baseline_p50_ms"] > 0


def test_bench_sim_json_shape():
    result = _tabletalk("bench", "sim", "--json", "--episodes", "4", timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    report = json.loads(result.stdout)
    physics = report["physics_steps_per_s"]
    assert physics["value"] > 0 and physics["baseline"] > 0
    assert set(report["skills"]) == {"pick", "place", "push"}
    assert set(report["render_ms"]) == {"64", "128"}
    assert report["real_time_factor"] > 0
    episodes = report["oracle_episodes_per_min"]
    assert episodes["value"] > 0 and episodes["baseline"] > 0


def test_bench_model_json_shape():
    result = _tabletalk(
        "bench", "model", "--json", "--requests", "8", "--clients", "1,4", "--threads", "1",
        timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    assert "throughput over the bus" in result.stderr  # progress goes to stderr
    report = json.loads(result.stdout)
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
    assert (
        report["decode_tokens_per_s"]["value"] > 0 and report["decode_tokens_per_s"]["baseline"] > 0
    )
    assert report["peak_rss_bytes"] > 0 and report["service_peak_rss_bytes"] > 0
    assert report["torch_threads"] == 1
