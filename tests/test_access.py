"""The bus as a trust boundary (issue 15), on a real router with a deployment's credentials
and access control, a real sim and a real profiles service:

- a client without credentials, or with a wrong password, is not admitted at all;
- a person may talk as themself, read their own profile and look at the scene, and every
  other action of the probe's matrix is refused by the router: another person's profile,
  erasing it, resetting or disturbing the sim, answering as the model host, and publishing
  the assistant's events, for themself or for anyone else.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh

from bus import certs, credentials, keys
from bus.liveliness import list_alive
from bus.profile_messages import (
    ApplyReply,
    ApplyRequest,
    Counts,
    ForgetRequest,
    GetRequest,
    ProfileView,
)
from bus.rpc import ServiceUnavailable, request
from bus.schema import encode
from bus.session import BusConfig, RouterUnreachable, open_session
from bus.sim_client import SimClient
from bus.sim_messages import (
    Disturbance,
    Observation,
    ResetRequest,
    StateRequest,
)
from tabletalk.local_graph import free_endpoint
from tests.conftest import Processes, wait_listening, wait_until

DOCTOR_STARTED_S = 8.0  # a doctor process has imported and tried the router by then
REFUSED_S = 1.5  # a query the router drops finds nobody: it ends after its timeout


@dataclass(frozen=True)
class Secured:
    """One stack for the module: a router with the deployment's credentials and access
    control, a sim and a profiles service, each joined as its role; ann and bob are people."""

    endpoint: str
    deployment: tuple[Path, credentials.Deployment]


def _secured_env(endpoint: str, folder: Path, tmp_path: Path) -> dict[str, str]:
    """The environment of processes that join with the deployment in ``folder``."""
    env = {**os.environ, "TABLETALK_ROUTER": endpoint, "PYTHONUNBUFFERED": "1",
           credentials.AUTH_ENV: str(folder), "TABLETALK_PROFILES_DB": str(tmp_path / "p.db"),
           "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1"}  # fmt: skip
    env.pop("TABLETALK_PARENT_PID", None)
    return env


@pytest.fixture(scope="module")
def secured(tmp_path_factory) -> Iterator[Secured]:
    tmp_path, endpoint = tmp_path_factory.mktemp("secured"), free_endpoint()
    folder = tmp_path / "auth"
    credentials.ensure(folder, endpoint)
    credentials.add_person(folder, "ann")
    deployment = (folder, credentials.add_person(folder, "bob")[0])
    procs = Processes(_secured_env(endpoint, folder, tmp_path))
    try:
        procs.tabletalk("router")
        wait_listening(int(endpoint.rsplit(":", 1)[1]))
        procs.start(procs_argv("sim", "--robot", "sim", "--publish-hz", "2", "--camera-hz", "0"),
                    env={credentials.IDENTITY_ENV: "sim"})  # fmt: skip
        procs.start(procs_argv("profiles"), env={credentials.IDENTITY_ENV: "profiles"})
        with _as(deployment, endpoint, credentials.ADMIN) as admin:
            wait_until(lambda: {s.role for s in list_alive(admin)} >= {"sim", "profiles"}, 60)
        yield Secured(endpoint, deployment)
    finally:
        procs.close()


def procs_argv(*args: str) -> list[str]:
    return [sys.executable, "-m", "tabletalk", *args]


def _as(deployment, endpoint: str, who: str, password: str | None = None) -> zenoh.Session:
    _, d = deployment
    return open_session(BusConfig(router=endpoint, user=who, password=password or d.password(who)))


def _answers(session: zenoh.Session, key: str, message, reply_type) -> bool:
    """Whether anyone answered (a query the router drops reaches nobody)."""
    try:
        request(session, key, message, reply_type, timeout_s=REFUSED_S)
    except ServiceUnavailable:
        return False
    return True


def test_no_credentials_or_a_wrong_password_is_not_admitted(secured):
    endpoint, deployment = secured.endpoint, secured.deployment
    with pytest.raises(RouterUnreachable, match="admits only a deployment's credentials"):
        open_session(BusConfig(router=endpoint))
    with pytest.raises(RouterUnreachable, match="refused the credentials of 'ann'"):
        _as(deployment, endpoint, "ann", password="not-her-password")


def test_a_person_reaches_only_their_own_keys_and_the_scene(secured):
    endpoint, deployment = secured.endpoint, secured.deployment
    with _as(deployment, endpoint, credentials.ADMIN) as admin:
        sim = SimClient(admin, "sim")
        sim.reset(ResetRequest(seed=2, objects=3))
        before = sim.state()
        request(admin, keys.profiles("bob", "apply"), ApplyRequest(text="call me Bob"),
                ApplyReply, timeout_s=20)  # fmt: skip
    with _as(deployment, endpoint, "ann") as ann:
        # allowed: her own profile, the scene
        assert _answers(ann, keys.profiles("ann", "get"), GetRequest(), ProfileView)
        assert _answers(ann, keys.sim("sim", "state"), StateRequest(), Observation)
        # refused at the router: another's profile, erasing it, driving the sim
        assert not _answers(ann, keys.profiles("bob", "get"), GetRequest(), ProfileView)
        assert not _answers(ann, keys.profiles("bob", "forget"), ForgetRequest(), Counts)
        reset = ResetRequest(seed=5, objects=4)
        assert not _answers(ann, keys.sim("sim", "reset"), reset, Observation)
        ann.put(keys.sim("sim", "disturb"), encode(Disturbance(object=1, to=[0.2, 0.2])))
    got: list[zenoh.Sample] = []
    seen = threading.Event()
    with (
        _as(deployment, endpoint, "bob") as bob,
        _as(deployment, endpoint, credentials.ADMIN) as admin,
        _as(deployment, endpoint, "ann") as ann,
        bob.declare_subscriber(keys.assistant("bob", "events"),
                               lambda s: (got.append(s), seen.set())),
        # the impersonation: a model host of her own
        ann.declare_queryable(keys.model("step"), lambda q: q.reply(q.key_expr, b"{}")),
    ):  # fmt: skip
        ann.put(keys.assistant("bob", "events"), b'{"forged": true}')  # forged events
        assert not seen.wait(1.0), got
        assert not list(admin.get(keys.model("step"), payload=b"{}", timeout=REFUSED_S))
        view = request(admin, keys.profiles("bob", "get"), GetRequest(), ProfileView)
        assert [p.words for p in view.preferences] == ["call me Bob"]  # not erased
        after = SimClient(admin, "sim").state()
        assert after.world == before.world and after.disturbances == before.disturbances


def test_across_hosts_the_bus_is_mutual_tls_with_the_deployments_own_ca(
    tmp_path, monkeypatch, endpoint
):
    """`tabletalk certs init` / `issue`: the router and the sim speak TLS with certificates
    of the deployment's CA; a client showing one from another CA, or speaking plain TCP to
    the TLS port, is not admitted (on top of the credentials)."""
    tls = endpoint.replace("tcp/", "tls/")
    ca, host, rogue = tmp_path / "ca", tmp_path / "host", tmp_path / "rogue"
    for args in (("certs", "init", "--ca", str(ca)),
                 ("certs", "issue", "h1", "--host", "127.0.0.1", "--host", "localhost",
                  "--out", str(host), "--ca", str(ca)),
                 ("certs", "init", "--ca", str(rogue)),
                 ("certs", "issue", "x", "--host", "127.0.0.1", "--out", str(rogue / "x"),
                  "--ca", str(rogue))):  # fmt: skip
        made = subprocess.run(procs_argv(*args), capture_output=True, text=True, timeout=60)
        assert made.returncode == 0, made.stderr
    assert (host / "host.key").stat().st_mode & 0o077 == 0
    auth = tmp_path / "auth"
    deployment = credentials.ensure(auth, tls)
    env = {**os.environ, "TABLETALK_ROUTER": tls, credentials.AUTH_ENV: str(auth),
           certs.CERTS_ENV: str(host), "PYTHONUNBUFFERED": "1", "MUJOCO_GL": "egl"}  # fmt: skip
    env.pop("TABLETALK_PARENT_PID", None)
    procs = Processes(env)
    admin = {"user": credentials.ADMIN, "password": deployment.password(credentials.ADMIN)}
    try:
        procs.tabletalk("router")
        wait_listening(int(endpoint.rsplit(":", 1)[1]))
        procs.start(procs_argv("sim", "--robot", "sim", "--publish-hz", "0", "--camera-hz", "0"),
                    env={credentials.IDENTITY_ENV: "sim"})  # fmt: skip
        monkeypatch.setenv(certs.CERTS_ENV, str(host))
        with open_session(BusConfig(router=tls, **admin)) as session:
            wait_until(lambda: any(s.role == "sim" for s in list_alive(session)), 60)
            assert SimClient(session, "sim").state().robot == "sim"
        monkeypatch.setenv(certs.CERTS_ENV, str(rogue / "x"))
        with pytest.raises(RouterUnreachable):
            open_session(BusConfig(router=tls, **admin))
        with pytest.raises(RouterUnreachable):
            open_session(BusConfig(router=endpoint, **admin))  # plain TCP to the TLS port
    finally:
        procs.close()


@pytest.mark.parametrize(
    ("endpoint", "secured"),
    [
        ("tcp/127.0.0.1:7447", "tcp/127.0.0.1:7447"),  # this machine only: kept
        ("tcp/localhost:7447", "tcp/localhost:7447"),
        ("tcp/[::1]:7447", "tcp/[::1]:7447"),
        ("tcp/192.168.1.20:7447", "tls/192.168.1.20:7447"),  # other hosts may reach it
        ("tcp/0.0.0.0:7447", "tls/0.0.0.0:7447"),
        ("tcp/robots.lab:7447", "tls/robots.lab:7447"),
        ("tls/192.168.1.20:7447", "tls/192.168.1.20:7447"),
        ("unixsock-stream//tmp/tt.sock", "unixsock-stream//tmp/tt.sock"),
    ],
)
def test_a_router_other_hosts_may_reach_speaks_tls_by_default(endpoint, secured):
    assert certs.secured(endpoint) == secured


def test_ups_certificate_names_the_routers_host_when_other_hosts_may_reach_it(tmp_path):
    """What `up --router tcp/10.1.2.3:P` makes: a CA and a certificate valid for loopback
    and for 10.1.2.3, so services here and hosts there verify the same router."""
    local = certs.ensure_local(tmp_path, router="tls/10.1.2.3:7447")
    shown = ["openssl", "x509", "-in", str(local.cert), "-noout", "-ext", "subjectAltName"]
    text = subprocess.run(shown, capture_output=True, text=True, check=True).stdout
    assert "IP Address:10.1.2.3" in text and "IP Address:127.0.0.1" in text
    assert certs.ensure_local(tmp_path).cert != local.cert  # loopback only: its own folder


def test_a_doctor_waiting_beside_a_starting_stack_joins_with_the_credentials_it_writes(tmp_path):
    """`tabletalk up` then `tabletalk doctor --wait` at once: the doctor starts before up has
    written the deployment's credentials, and must join with them once they are there."""
    endpoint, data = free_endpoint(), tmp_path / "data"
    env = {**os.environ, "XDG_DATA_HOME": str(data), "TABLETALK_ROUTER": endpoint}
    env.pop(credentials.AUTH_ENV, None)  # the doctor finds up's folder itself
    env.pop("TABLETALK_PARENT_PID", None)
    procs = Processes(env)
    try:
        doctor = procs.tabletalk("doctor", "--json", "--wait", "40", "--expect", "router")
        folder = data / "tabletalk" / "auth"  # credentials.default_folder() under XDG_DATA_HOME
        time.sleep(DOCTOR_STARTED_S)  # it has started and tried, with no credentials there
        assert doctor.poll() is None and not folder.exists()
        credentials.ensure(folder, endpoint)
        procs.start(procs_argv("router"), env={credentials.AUTH_ENV: str(folder)})
        out, _ = doctor.communicate(timeout=60)
    finally:
        procs.close()
    assert doctor.returncode == 0, out.decode()
