"""`tabletalk eval` end to end: private sim processes, the oracle and the random floor."""

from __future__ import annotations

import hashlib
import json

from tasks.suites import SUITES

EPISODES = "6"


def _eval(procs, *args: str) -> dict:
    result = procs.run("eval", "--json", "--episodes", EPISODES, *args, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    return json.loads(result.stdout)


def test_oracle_answers_and_plans_tamp(procs):
    report = _eval(procs, "--planner", "oracle", "--suite", "tamp", "--objects", "3-5")
    assert report["planner"] == "oracle" and report["suite"] == "tamp"
    assert set(report["results"]) == set(SUITES["tamp"])
    for task_id, result in report["results"].items():
        assert result["n"] == int(EPISODES), task_id
        assert result["metric"] == ("accuracy" if task_id.startswith("q") else "success")
        assert result["value"] == 1.0, (task_id, result)


def test_random_planner_is_a_floor(procs):
    report = _eval(procs, "--planner", "random", "--suite", "tamp", "--objects", "6")
    values = [r["value"] for r in report["results"].values()]
    assert sum(values) / len(values) < 0.7


def test_mobile_f1_and_the_disturb_split(procs):
    mobile = _eval(procs, "--suite", "mobile", "--objects", "8")
    assert {r["metric"] for r in mobile["results"].values()} == {"f1"}
    assert all(r["value"] == 1.0 for r in mobile["results"].values())
    disturbed = _eval(procs, "--suite", "tamp", "--split", "disturb", "--objects", "3-5")
    assert disturbed["split"] == "disturb"
    assert disturbed["results"]["p2"]["value"] == 1.0


def test_bad_arguments_are_named(procs):
    result = procs.run("eval", "--suite", "everything")
    assert result.returncode != 0 and "unknown suite 'everything'" in result.stderr
    result = procs.run("eval", "--objects", "7")
    assert result.returncode != 0 and "unknown object count '7'" in result.stderr


def test_shipped_model_plans_closed_loop(procs):
    """The shipped checkpoint, loaded by default, grasps and stacks in the physics."""
    report = _eval(procs, "--planner", "model", "--suite", "tamp", "--objects", "3-5")
    assert report["planner"] == "model"
    assert report["results"]["p1"]["value"] >= 0.5, report["results"]
    assert report["results"]["p2"]["value"] >= 0.5, report["results"]


def test_missing_checkpoint_is_a_clear_error(procs, tmp_path):
    result = procs.run("eval", "--planner", "model", "--checkpoint", str(tmp_path))
    assert result.returncode != 0 and "no model.safetensors in checkpoint folder" in result.stderr


def test_your_own_wording_runs_its_families_only(procs, tmp_path):
    """`--templates`: the shipped model planned from a wording it never trained on; only the
    file's family ran, and the report names the file by its sha256."""
    mine = tmp_path / "mine.json"
    mine.write_text(json.dumps({"p1": ["Grab {e} for me.", "I would like {e} in my hand."]}))
    result = procs.run(
        "eval", "--json", "--episodes", "2", "--planner", "model", "--suite", "tamp",
        "--templates", str(mine), timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    report = json.loads(result.stdout)
    assert set(report["results"]) == {"p1"} and report["results"]["p1"]["n"] == 2
    assert report["templates_sha256"] == hashlib.sha256(mine.read_bytes()).hexdigest()


def test_a_bad_templates_file_is_named(procs, tmp_path):
    bad = tmp_path / "mine.json"
    bad.write_text(json.dumps({"p1": ["Grab {thing}"]}))
    result = procs.run("eval", "--templates", str(bad))
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert "template 'Grab {thing}' fills ['thing']" in result.stderr
    result = procs.run("eval", "--templates", str(tmp_path / "none.json"))
    assert result.returncode != 0 and "cannot read --templates" in result.stderr
