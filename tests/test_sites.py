"""Two sites (issue 17 item 2): two Linux network namespaces on this machine stand for two
sites, each with its own router, joined by one veth pair (the link between sites):

- site ``a``: the people's site: a router, profiles and the assistant; the person runs
  ``tabletalk ask`` there;
- site ``b``: the robot's site: a router, the sim and the model host.

Each site's services connect to their own router over loopback; b's router links to a's
(``tabletalk router --connect``). Everything is mutual TLS with one CA, and each router
knows the other by its certificate's name (``--peer``): what crosses between them is only
bus.access's site rules, the robots' keys. A turn asked at site a is done by the sim at site
b, judged on the sim's state read at b; a listener at each site during that turn shows what
reached it: the person's messages and events are seen at a and never at b, the sim's scene
at both, and nobody at b sees the people's services alive or can ask for a profile.

Needs root (namespaces, veths); skipped with the reason elsewhere. Every address is inside
the namespaces this test made (10.78.0.0/30), and it removes them at the end.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from bus import certs, credentials
from bus.schema import decode, encode
from bus.sim_messages import Observation
from tasks.goals import StackGoal
from tests.conftest import Processes
from tests.netns import Namespaces, made, run
from tests.test_assistant import ONE_RED, by_color

PORT = 7447
ADDRESS = {"a": "10.78.0.1", "b": "10.78.0.2"}  # each site's end of the link between them
LOCAL = f"tls/127.0.0.1:{PORT}"  # where a site's own services reach its router
READY_S = 120
TURN_S = 240.0
ASK_BOUND_S = TURN_S + 30.0
LISTEN_S = 60.0  # the most a site's listener hears the bus: it stops when the turn has ended
TAIL_S = 1.0  # after the turn, how long the listeners go on hearing late samples
PEOPLE_SIDE = ("assistant", "profiles")  # key roots that must stay at the people's site

# A listener as the operator at its site: every key it hears under the namespace until a
# line comes on its stdin (or LISTEN_S seconds), as "root/next" (e.g. "sim/sim",
# "assistant/ada"), printed as JSON. It also subscribes to the scenes by name: a
# subscription to everything is not passed on to the other site (only one to the robots'
# keys is), so at a only that one hears the sim.
LISTENER = """
import json, select, sys
from bus import keys
from bus.session import BusConfig, open_session
heard = set()
with open_session(BusConfig.from_env()) as session:
    ns = keys.namespace()
    def hear(sample):
        heard.add("/".join(str(sample.key_expr)[len(ns) + 1 :].split("/")[:2]))
    subscribers = [session.declare_subscriber(f"{ns}/{k}", hear) for k in ("**", "sim/**")]
    print("listening", flush=True)
    select.select([sys.stdin], [], [], float(sys.argv[1]))
    for subscriber in subscribers:
        subscriber.undeclare()
print(json.dumps(sorted(heard)), flush=True)
"""


@pytest.fixture(scope="module")
def sites() -> Iterator[Namespaces]:
    with made("ts", tuple(ADDRESS)) as s:
        run("ip", "link", "add", "tsa", "netns", s.ns("a"),
            "type", "veth", "peer", "name", "tsb", "netns", s.ns("b"))  # fmt: skip
        for site, address in ADDRESS.items():
            run(*s.exec(site, "ip", "addr", "add", f"{address}/30", "dev", f"ts{site}"))
            run(*s.exec(site, "ip", "link", "set", f"ts{site}", "up"))
        yield s


@dataclass
class Graph:
    sites: Namespaces
    procs: Processes
    env: dict[str, dict[str, str]]  # each site's environment: its certificates, credentials

    def run_at(self, site: str, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
        """`tabletalk ARGS` as the operator at ``site``."""
        argv = self.sites.exec(site, sys.executable, "-m", "tabletalk", *args)
        return subprocess.run(argv, capture_output=True, text=True, timeout=timeout,
                              env=self.env[site])  # fmt: skip

    def listen(self, site: str) -> subprocess.Popen[str]:
        argv = self.sites.exec(site, sys.executable, "-c", LISTENER, str(LISTEN_S))
        return subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=self.env[site])  # fmt: skip

    def state(self) -> Observation:
        """The sim's own state, read at the robot's site."""
        shown = self.run_at("b", "sim", "state", "--json")
        assert shown.returncode == 0, shown.stderr
        return decode(shown.stdout.encode(), Observation)


@pytest.fixture(scope="module")
def graph(sites: Namespaces, tmp_path_factory) -> Iterator[Graph]:
    tmp = tmp_path_factory.mktemp("sites")
    ca = tmp / "ca"
    certs.init(ca)
    auth = {site: tmp / f"auth-{site}" for site in ADDRESS}
    credentials.ensure(auth["a"], LOCAL)
    credentials.add_person(auth["a"], "ada")
    shutil.copytree(auth["a"], auth["b"])  # one deployment: its credentials copied to b
    env: dict[str, dict[str, str]] = {}
    for site, address in ADDRESS.items():
        site_certs = tmp / f"certs-{site}"
        certs.issue(ca, f"site-{site}", ["127.0.0.1", address], site_certs)
        env[site] = {**os.environ, credentials.AUTH_ENV: str(auth[site]),
                     certs.CERTS_ENV: str(site_certs), "TABLETALK_ROUTER": LOCAL,
                     "TABLETALK_PROFILES_DB": str(tmp / "profiles.db"), "PYTHONUNBUFFERED": "1",
                     "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1"}  # fmt: skip
        env[site].pop("TABLETALK_PARENT_PID", None)
    procs = Processes(env["a"])
    g = Graph(sites, procs, env)
    logs = tmp / "logs"
    logs.mkdir()

    def start(site: str, role: str, *args: str) -> None:
        out = (logs / f"{site}-{role}.log").open("wb")
        procs.start(sites.exec(site, sys.executable, "-m", "tabletalk", *args),
                    env={**env[site], credentials.IDENTITY_ENV: role}, stdout=out)  # fmt: skip

    listen = f"tls/0.0.0.0:{PORT}"
    try:
        start("a", "router", "--router", listen, "router", "--peer", "site-b")
        start("b", "router", "--router", listen, "router",
              "--connect", f"tls/{ADDRESS['a']}:{PORT}", "--peer", "site-a")  # fmt: skip
        start("b", "sim", "sim", "--robot", "sim", "--publish-hz", "2", "--camera-hz", "0")
        start("b", "model", "model", "--threads", "1", "--id", "sites")
        start("a", "profiles", "profiles")
        start("a", "assistant", "assistant")
        shown = g.run_at("a", "doctor", "--json", "--wait", str(READY_S), "--expect",
                         "router,sim,model,profiles,assistant", timeout=READY_S + 30)  # fmt: skip
        assert json.loads(shown.stdout)["ok"] is True, shown.stdout + _tails(logs)
        yield g
    finally:
        procs.close()


def _tails(logs: Path) -> str:
    return "".join(f"\n--- {p.name}\n{p.read_text()[-1500:]}" for p in sorted(logs.iterdir()))


def _roles(report: str) -> list[str]:
    return sorted(s["role"] for s in json.loads(report)["services"])


def test_a_person_at_one_site_moves_the_robot_at_the_other(graph, tmp_path):
    scene = tmp_path / "scene.json"
    scene.write_bytes(encode(ONE_RED))
    done = graph.run_at("a", "sim", "reset", "--scene", str(scene))  # across the sites
    assert done.returncode == 0, done.stderr
    obs = graph.state()
    red, blue = by_color(obs, "red"), by_color(obs, "blue")
    listeners = {site: graph.listen(site) for site in ADDRESS}
    for listener in listeners.values():
        assert listener.stdout.readline().strip() == "listening", listener.stderr.read()
    asked = graph.run_at("a", "ask", "--user", "ada", "--json", "--timeout", str(TURN_S),
                         "put the red block on the blue one", timeout=ASK_BOUND_S)  # fmt: skip
    time.sleep(TAIL_S)
    heard = {}
    for site, listener in listeners.items():
        out, err = listener.communicate(input="stop\n", timeout=LISTEN_S + 30)
        assert listener.returncode == 0, err[-2000:]
        heard[site] = json.loads(out.strip().splitlines()[-1])
    summary = json.loads(asked.stdout)
    assert summary["success"] is True, (summary.get("reply"), asked.stderr[-2000:])
    assert StackGoal(red, blue).holds(graph.state())
    print(f"heard at a: {heard['a']}; at b: {heard['b']}")
    # the same listener hears the person's words at their own site, never at the robot's
    assert "assistant/ada" in heard["a"], heard
    assert not [k for k in heard["b"] if k.split("/")[0] in PEOPLE_SIDE], heard
    assert any(k.startswith("sim/") for k in heard["a"]) and any(
        k.startswith("sim/") for k in heard["b"]
    ), heard  # the robot's scene crosses to the people's site


def test_only_the_robots_side_is_seen_from_the_robots_site(graph):
    at_a = graph.run_at("a", "doctor", "--json")
    at_b = graph.run_at("b", "doctor", "--json")
    assert _roles(at_a.stdout) == ["assistant", "model", "profiles", "router", "router", "sim"]
    assert _roles(at_b.stdout) == ["model", "router", "router", "sim"], at_b.stdout
    profile = graph.run_at("b", "profile", "show", "--user", "ada", "--json", timeout=90)
    assert profile.returncode != 0 and "profiles service" in profile.stderr, profile
