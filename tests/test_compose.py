"""compose.yaml is real: each service's command, started as a local process, forms the graph.

No Docker engine runs here, so the test reads compose.yaml and starts every service's command
as a local process with the router endpoint rewritten to a free loopback port, then asks
`tabletalk doctor` whether the graph came up.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import yaml

from tabletalk import services
from tests.conftest import REPO, free_port

COMPOSE_ROUTER = "tcp/router:7447"
COMPOSE_LISTEN = "tcp/0.0.0.0:7447"
COMPOSE_DATA = "/data/"  # where compose mounts volumes
UP_WITHIN_S = 30


def _compose() -> dict:
    return yaml.safe_load((REPO / "compose.yaml").read_text())


def _always_on(compose: dict) -> dict[str, dict]:
    """Services that `docker compose up` starts (not the on-demand ones behind a profile)."""
    return {name: spec for name, spec in compose["services"].items() if not spec.get("profiles")}


def test_compose_lists_exactly_the_supervised_graph():
    assert sorted(_always_on(_compose())) == sorted(services.expected_roles())


def test_compose_services_share_one_image_and_reach_the_router():
    compose = _compose()
    images = {spec["image"] for spec in compose["services"].values()}
    assert len(images) == 1
    for name, spec in compose["services"].items():
        assert spec["environment"]["TABLETALK_ROUTER"] == COMPOSE_ROUTER, name
        assert spec["command"][0] == "tabletalk", name


def _local_arg(arg: str, local: str, tmp_path) -> str:
    """The router endpoint becomes a loopback one; paths in volumes (/data/…) a temp folder."""
    if arg in (COMPOSE_ROUTER, COMPOSE_LISTEN):
        return local
    if arg.startswith(COMPOSE_DATA):
        return str(tmp_path / arg[len(COMPOSE_DATA) :])
    return arg


def _fleet(compose: dict) -> dict[str, dict]:
    """The robots `docker compose --profile fleet up` adds beside the always-on sim."""
    return {name: spec for name, spec in compose["services"].items()
            if "fleet" in spec.get("profiles", [])}  # fmt: skip


def test_compose_commands_bring_the_graph_up_as_local_processes(procs, tmp_path):
    """With its credentials too: the router makes them in the shared volume, every service
    joins as its role, and doctor (as the operator) sees them all, the fleet profile's
    robots among them."""
    local = f"tcp/127.0.0.1:{free_port()}"
    env: dict[str, str] = {}
    compose = _compose()
    fleet = _fleet(compose)
    assert len(fleet) >= 3 and all(spec["command"][1] == "sim" for spec in fleet.values())
    for spec in [*_always_on(compose).values(), *fleet.values()]:
        argv = [_local_arg(arg, local, tmp_path) for arg in spec["command"][1:]]
        env = {k: _local_arg(str(v), local, tmp_path) for k, v in spec["environment"].items()}
        procs.start([sys.executable, "-m", "tabletalk", *argv], env={**os.environ, **env})
    operator = {**os.environ, **env, "TABLETALK_IDENTITY": "admin"}
    result = subprocess.run(
        [sys.executable, "-m", "tabletalk", "--router", local, "doctor", "--json", "--wait",
         str(UP_WITHIN_S)], env=operator, cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    report = json.loads(result.stdout)
    assert result.returncode == 0, report
    roles = sorted(s["role"] for s in report["services"])
    assert roles == sorted(services.expected_roles() + ["sim"] * len(fleet))
    robots = {s["id"] for s in report["services"] if s["role"] == "sim"}
    assert robots == {"sim", *(spec["command"][3] for spec in fleet.values())}
    assert (tmp_path / "auth" / "credentials.json").stat().st_mode & 0o077 == 0  # owner only
    anonymous = {**operator, "TABLETALK_AUTH": "off"}
    refused = subprocess.run(
        [sys.executable, "-m", "tabletalk", "--router", local, "doctor", "--json"],
        env=anonymous, cwd=REPO, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert refused.returncode != 0
