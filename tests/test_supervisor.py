"""`tabletalk up` and `tabletalk doctor` as a user runs them: real processes, real signals."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import threading

from bus import credentials
from bus.session import BusConfig
from tabletalk import services
from tabletalk.services import ServiceSpec
from tabletalk.supervisor import Supervisor
from tests.conftest import wait_until

UP_READY_S = 30.0
BACK_WITHIN_S = 10.0
STOP_WITHIN_S = 5.0
ORPHANS_GONE_WITHIN_S = 30.0  # a child polls its parent every 0.5 s, then shuts down: on a
# loaded 2-core machine (a make test beside it) that took over 5 s once
FLEET_READY_S = 120.0  # four sims, the model host, profiles and the assistant on 2 cores
MOVED_M = 0.005  # an object of another robot has not moved: within this, in x, y and z


def _doctor(procs, wait: float = 0.0) -> tuple[int, dict]:
    result = procs.run("doctor", "--json", "--wait", str(wait))
    return result.returncode, json.loads(result.stdout)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _service_pids(report: dict) -> dict[str, int]:
    return {s["role"]: s["pid"] for s in report["services"]}


def test_doctor_without_a_router_says_so(procs):
    result = procs.run("doctor")
    assert result.returncode == 2
    assert "cannot reach the router" in result.stderr


def test_doctor_lists_the_router(router, procs):
    result = procs.run("doctor", "--json", "--expect", "router")
    code, report = result.returncode, json.loads(result.stdout)
    assert code == 0 and report["ok"] and report["missing"] == []
    (service,) = report["services"]
    assert service["role"] == "router" and service["rtt_ms"] > 0 and service["pid"] > 0


def test_doctor_names_a_missing_service(router, procs):
    result = procs.run("doctor", "--expect", "router,nosuchservice")
    assert result.returncode == 1
    assert "MISSING: nosuchservice" in result.stderr
    report = json.loads(procs.run("doctor", "--json", "--expect", "router,nosuchservice").stdout)
    assert report["missing"] == ["nosuchservice"] and not report["ok"]


def test_up_restarts_a_killed_child_and_stops_cleanly(procs, tmp_path, endpoint):
    """Under the deployment's credentials, as `make run` starts it: the router, killed and
    restarted, admits every service again, a person's `ask` (their own credentials) then
    stacks the seed scene's red block on its blue one, judged on the sim's state, and a
    process without credentials cannot even join."""
    folder = tmp_path / "auth"
    credentials.ensure(folder, endpoint)
    credentials.add_person(folder, "ann")
    procs.env[credentials.AUTH_ENV] = str(folder)
    up = procs.tabletalk("up", "--headless")
    code, report = _doctor(procs, wait=UP_READY_S)
    assert code == 0, report
    assert sorted(_service_pids(report)) == sorted(services.expected_roles())
    before = _service_pids(report)

    victim = "router"
    os.kill(before[victim], signal.SIGKILL)

    def back() -> bool:
        code, report = _doctor(procs)
        pids = _service_pids(report)
        return code == 0 and victim in pids and pids[victim] != before[victim]

    wait_until(back, BACK_WITHIN_S, interval_s=0.5)
    said = procs.run("ask", "--user", "ann", "--json", "put the red block on the blue one",
                     timeout=240)  # fmt: skip
    assert said.returncode == 0, said.stderr[-2000:]
    state = json.loads(procs.run("sim", "state", "--json").stdout)
    ids = {o["color"]: o["id"] for o in state["objects"]}
    red = next(o for o in state["objects"] if o["color"] == "red")
    assert red["resting_on"] == ids["blue"], state
    anonymous = subprocess.run(
        [sys.executable, "-m", "tabletalk", "sim", "state"], capture_output=True, text=True,
        env={**procs.env, credentials.AUTH_ENV: "off"}, timeout=60,
    )  # fmt: skip
    assert anonymous.returncode != 0 and "admits only a deployment" in anonymous.stderr
    after = _service_pids(_doctor(procs)[1])

    up.send_signal(signal.SIGINT)  # Ctrl-C, as a person stops it
    up.wait(timeout=STOP_WITHIN_S + 5)
    log = up.stdout.read().decode()
    assert "restarting" in log and "all services stopped" in log and up.returncode == 0
    lines = log.splitlines()  # every child's output is prefixed with its name
    assert any(line.strip().startswith("router |") and "listening" in line for line in lines)
    for pid in after.values():
        wait_until(lambda pid=pid: not _pid_alive(pid), 2.0)


def test_children_stop_when_the_supervisor_is_killed(procs):
    up = procs.tabletalk("up", "--headless")
    code, report = _doctor(procs, wait=UP_READY_S)
    assert code == 0, report
    up.send_signal(signal.SIGKILL)
    for pid in _service_pids(report).values():  # each closes its bus session and exits
        wait_until(lambda pid=pid: not _pid_alive(pid), ORPHANS_GONE_WITHIN_S)


def test_a_child_that_keeps_crashing_is_said_loudly_and_retried_slowly(endpoint):
    """Issue 15: five deaths in 10.6 s used to give up on a service for good."""
    out = io.StringIO()
    broken = ServiceSpec("broken", ("router", "--listen", "not-an-endpoint"))
    supervisor = Supervisor(BusConfig(router=endpoint), (broken,), out=out, slow_retry_s=2.0)
    runner = threading.Thread(target=supervisor.run)
    runner.start()
    try:
        wait_until(lambda: "broken KEEPS CRASHING" in out.getvalue(), 40.0, interval_s=0.2)
        assert out.getvalue().count("started broken") == 5
        wait_until(lambda: out.getvalue().count("started broken") == 6, 20.0, interval_s=0.2)
    finally:
        supervisor.stop.set()
        runner.join(timeout=10)
    log = out.getvalue()
    assert "retrying every 2 s" in log and "GIVING UP" not in log
    assert "bad Zenoh endpoint 'not-an-endpoint'" in log


def test_a_fleet_of_four_and_a_turn_on_r3_moves_only_r3s_blocks(procs, tmp_path, endpoint):
    """`up --headless --robots 4`: doctor lists the four sims, one model host serves them,
    and `ask --robot r3` stacks r3's red block on its blue one while r1, r2 and r4 stay as
    they were, judged on each sim's own state."""
    folder = tmp_path / "auth"
    credentials.ensure(folder, endpoint)
    credentials.add_person(folder, "sam")
    procs.env[credentials.AUTH_ENV] = str(folder)
    up = procs.tabletalk("up", "--headless", "--robots", "4")
    try:
        code, report = _doctor(procs, wait=FLEET_READY_S)
        assert code == 0, report
        robots = sorted(s["id"] for s in report["services"] if s["role"] == "sim")
        assert robots == ["r1", "r2", "r3", "r4"]
        assert [s["role"] for s in report["services"]].count("model") == 1

        def state(robot: str) -> dict:
            shown = procs.run("sim", "--robot", robot, "state", "--json")
            assert shown.returncode == 0, shown.stderr
            return json.loads(shown.stdout)

        before = {robot: state(robot) for robot in robots}
        said = procs.run("ask", "--user", "sam", "--robot", "r3", "--json",
                         "put the red block on the blue one", timeout=240)  # fmt: skip
        assert said.returncode == 0, said.stderr[-2000:]
        r3 = state("r3")
        ids = {o["color"]: o["id"] for o in r3["objects"]}
        red = next(o for o in r3["objects"] if o["color"] == "red")
        assert red["resting_on"] == ids["blue"], r3
        for robot in ("r1", "r2", "r4"):
            now = {o["id"]: o["position"] for o in state(robot)["objects"]}
            for o in before[robot]["objects"]:
                assert (
                    max(abs(a - b) for a, b in zip(now[o["id"]], o["position"], strict=True))
                    < MOVED_M
                ), robot
    finally:
        up.send_signal(signal.SIGINT)
        up.wait(timeout=STOP_WITHIN_S + 10)


def test_up_refuses_a_fleet_it_cannot_name_or_a_robot_it_does_not_have(procs):
    for args, said in ((("--robots", "0"), "bad robots 0"),
                       (("--robots", "2", "--robot", "sim"), "bad robot 'sim'")):  # fmt: skip
        result = procs.run("up", "--headless", *args)
        assert result.returncode == 2 and said in result.stderr, result.stderr
