"""The graph across hosts (issue 17): four Linux network namespaces on this machine stand
for four hosts, each joined to the router's by its own veth pair, and the bus between them
is mutual TLS with the deployment's CA and credentials:

- ``r``: the router, listening on every address it has;
- ``m``: the sim and the model host (the robot's machine);
- ``s``: profiles and the assistant (a server);
- ``p``: the person, who runs ``tabletalk ask`` and ``tabletalk sim`` as a client.

A turn asked at ``p`` is done by the sim at ``m``, judged on the sim's own state. Then the
link to ``m`` is cut for LINK_DOWN_S and restored while a turn runs: the turn finishes or
fails with a clear message, and nothing hangs; a turn after it works again.

Needs root (namespaces, veths); skipped with the reason elsewhere. Every address is inside
namespaces this test made (10.77.k.0/30), and it removes them all at the end.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from bus import certs, credentials
from bus.schema import decode, encode
from bus.sim_messages import Observation, Scene
from tasks.goals import StackGoal
from tests.conftest import Processes
from tests.netns import Namespaces, made, run
from tests.test_assistant import ONE_RED, by_color

PORT = 7447
HOSTS = ("m", "s", "p")  # each joined to the router's namespace by its own link
LINK_DOWN_S = 10.0
READY_S = 120
RECONNECT_S = 60  # after the link is back, the robot's host answers again within this
TURN_S = 240.0  # `ask --timeout`: the turn's own bound
ASK_BOUND_S = TURN_S + 30.0  # the process must have ended by then: nothing hangs


class Hosts(Namespaces):
    """The namespaces, and each host's address of the router."""

    @staticmethod
    def router_address(host: str) -> str:
        return f"10.77.{HOSTS.index(host) + 1}.1"

    @staticmethod
    def address(host: str) -> str:
        return f"10.77.{HOSTS.index(host) + 1}.2"

    def router_side(self, host: str) -> str:
        return f"tt{HOSTS.index(host)}r"  # the link's end in the router's namespace

    def endpoint(self, host: str) -> str:
        return f"tls/{self.router_address(host)}:{PORT}"


@pytest.fixture(scope="module")
def hosts() -> Iterator[Hosts]:
    with made("tt", ("r", *HOSTS)) as names:
        h = Hosts(names.prefix)
        for host in HOSTS:
            there = f"tt{HOSTS.index(host)}h"
            run("ip", "link", "add", h.router_side(host), "netns", h.ns("r"),
                "type", "veth", "peer", "name", there, "netns", h.ns(host))  # fmt: skip
            ends = (("r", h.router_side(host), h.router_address(host)),
                    (host, there, h.address(host)))  # fmt: skip
            for side, name, address in ends:
                run(*h.exec(side, "ip", "addr", "add", f"{address}/30", "dev", name))
                run(*h.exec(side, "ip", "link", "set", name, "up"))
        yield h


@dataclass
class Graph:
    hosts: Hosts
    procs: Processes
    env: dict[str, str]

    def run_at(self, host: str, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
        """`tabletalk ARGS` as the operator at ``host`` (the person's machine: "p")."""
        env = {**self.env, "TABLETALK_ROUTER": self.hosts.endpoint(host)}
        return subprocess.run(
            self.hosts.exec(host, sys.executable, "-m", "tabletalk", *args),
            capture_output=True, text=True, timeout=timeout, env=env,
        )  # fmt: skip

    def state(self) -> Observation:
        shown = self.run_at("p", "sim", "state", "--json")
        assert shown.returncode == 0, shown.stderr
        return decode(shown.stdout.encode(), Observation)


@pytest.fixture(scope="module")
def graph(hosts: Hosts, tmp_path_factory) -> Iterator[Graph]:
    tmp = tmp_path_factory.mktemp("hosts")
    auth, ca, host_certs = tmp / "auth", tmp / "ca", tmp / "certs"
    credentials.ensure(auth, hosts.endpoint("p"))
    credentials.add_person(auth, "ada")
    certs.init(ca)
    names = [hosts.router_address(h) for h in HOSTS]
    certs.issue(ca, "hosts", names, host_certs)
    env = {**os.environ, credentials.AUTH_ENV: str(auth), certs.CERTS_ENV: str(host_certs),
           "TABLETALK_PROFILES_DB": str(tmp / "profiles.db"), "PYTHONUNBUFFERED": "1",
           "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1"}  # fmt: skip
    env.pop("TABLETALK_PARENT_PID", None)
    procs = Processes(env)
    g = Graph(hosts, procs, env)

    def start(host: str, role: str, *args: str) -> None:
        at = {"TABLETALK_ROUTER": hosts.endpoint(host) if host != "r" else f"tls/0.0.0.0:{PORT}",
              credentials.IDENTITY_ENV: role}  # fmt: skip
        procs.start(hosts.exec(host, sys.executable, "-m", "tabletalk", *args), env=at)

    try:
        start("r", "router", "router", "--listen", f"tls/0.0.0.0:{PORT}")
        start("m", "sim", "sim", "--robot", "sim", "--publish-hz", "2", "--camera-hz", "0")
        start("m", "model", "model", "--threads", "1", "--id", "hosts")
        start("s", "profiles", "profiles")
        start("s", "assistant", "assistant")
        expected = "router,sim,model,profiles,assistant"
        shown = g.run_at("p", "doctor", "--json", "--wait", str(READY_S), "--expect", expected,
                         timeout=READY_S + 30)  # fmt: skip
        assert json.loads(shown.stdout)["ok"] is True, shown.stdout + shown.stderr[-2000:]
        yield g
    finally:
        procs.close()


def _reset(g: Graph, tmp_path: Path, scene: Scene) -> Observation:
    path = tmp_path / "scene.json"
    path.write_bytes(encode(scene))
    done = g.run_at("p", "sim", "reset", "--scene", str(path))
    assert done.returncode == 0, done.stderr
    return g.state()


def _ask(g: Graph, message: str) -> subprocess.Popen[str]:
    env = {**g.env, "TABLETALK_ROUTER": g.hosts.endpoint("p")}
    argv = g.hosts.exec("p", sys.executable, "-m", "tabletalk", "ask", "--user", "ada",
                        "--json", "--timeout", str(TURN_S), message)  # fmt: skip
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)  # fmt: skip


def test_a_turn_asked_on_one_host_is_done_by_the_robot_on_another(graph, tmp_path):
    obs = _reset(graph, tmp_path, ONE_RED)
    red, blue = by_color(obs, "red"), by_color(obs, "blue")
    out, err = _ask(graph, "put the red block on the blue one").communicate(timeout=ASK_BOUND_S)
    summary = json.loads(out)
    assert summary["success"] is True, (summary.get("reply"), err[-2000:])
    assert StackGoal(red, blue).holds(graph.state())


def test_a_link_cut_mid_turn_ends_the_turn_clearly_and_the_next_one_works(graph, tmp_path):
    obs = _reset(graph, tmp_path, ONE_RED)
    red, blue = by_color(obs, "red"), by_color(obs, "blue")
    asked = _ask(graph, "put the red block on the blue one")
    time.sleep(2.0)  # the turn is under way: understood, planning or moving
    link = graph.hosts.router_side("m")
    run(*graph.hosts.exec("r", "ip", "link", "set", link, "down"))
    try:
        time.sleep(LINK_DOWN_S)
    finally:
        run(*graph.hosts.exec("r", "ip", "link", "set", link, "up"))
    out, err = asked.communicate(timeout=ASK_BOUND_S)  # raises if it hangs
    if asked.returncode == 0:
        summary = json.loads(out)
        assert summary["success"] is True or summary["reply"], summary
        print(f"the cut turn: success {summary['success']}, reply {summary['reply']!r}")
    else:
        said = (out + err).strip()
        assert said and "Traceback" not in said, said[-2000:]
        print(f"the cut turn: exit {asked.returncode}, said {said[-300:]!r}")
    started = time.monotonic()
    back = graph.run_at("p", "doctor", "--json", "--wait", str(RECONNECT_S), "--expect",
                        "sim,model", timeout=RECONNECT_S + 30)  # fmt: skip
    assert json.loads(back.stdout)["ok"] is True, back.stdout  # the robot's host came back
    print(f"sim and model answered again {time.monotonic() - started:.1f} s after the link")
    obs = _reset(graph, tmp_path, ONE_RED)
    red, blue = by_color(obs, "red"), by_color(obs, "blue")
    out, err = _ask(graph, "put the red block on the blue one").communicate(timeout=ASK_BOUND_S)
    assert json.loads(out)["success"] is True, err[-2000:]
    assert StackGoal(red, blue).holds(graph.state())
