"""The profiles service over a real router: apply/get/retrieve/export/forget, change
notifications, bad requests, isolation between users, concurrent writer processes and a
kill -9 in the middle of writes; `tabletalk profile infer` and `profile show --db`."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh

from bus import keys
from bus.liveliness import list_alive
from bus.preference_values import Target
from bus.profile_messages import (
    ApplyReply,
    ApplyRequest,
    Counts,
    ExportRequest,
    ForgetRequest,
    GetRequest,
    InferReply,
    InferRequest,
    ProfileChanged,
    ProfileExport,
    ProfileView,
    RetrieveReply,
    RetrieveRequest,
    Scenario,
    SceneItem,
)
from bus.rpc import ServiceError, request
from bus.schema import decode
from bus.session import ROUTER_ENV, BusConfig, open_session
from profiles.store import ProfileStore
from tabletalk.local_graph import free_endpoint
from tests.conftest import REPO, Processes, wait_listening, wait_until

UP_WITHIN_S = 60
TIMEOUT_S = 20.0


def _start(procs, db) -> subprocess.Popen:
    return procs.tabletalk("profiles", "--db", str(db))


def _up(session) -> None:
    wait_until(lambda: any(s.role == "profiles" for s in list_alive(session)), UP_WITHIN_S)


@pytest.fixture
def db(tmp_path):
    return tmp_path / "profiles.db"


@dataclass
class Stack:
    router: str
    session: zenoh.Session
    procs: Processes
    db: Path


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> Iterator[Stack]:
    """One router and one profiles service for the module: the model loads once."""
    endpoint = free_endpoint()
    env = {**os.environ, ROUTER_ENV: endpoint, "PYTHONUNBUFFERED": "1"}
    env.pop("TABLETALK_PARENT_PID", None)
    procs = Processes(env)
    db = tmp_path_factory.mktemp("profiles") / "profiles.db"
    try:
        procs.tabletalk("router")
        wait_listening(int(endpoint.rsplit(":", 1)[1]))
        _start(procs, db)
        with open_session(BusConfig(router=endpoint)) as session:
            _up(session)
            yield Stack(endpoint, session, procs, db)
    finally:
        procs.close()


def ask(session, user, op, message, reply_type):
    return request(session, keys.profiles(user, op), message, reply_type, timeout_s=TIMEOUT_S)


def test_apply_get_retrieve_export_forget(stack):
    session = stack.session
    heard: list[ProfileChanged] = []
    sub = session.declare_subscriber(
        keys.profiles_changed("sam"),
        lambda s: heard.append(decode(s.payload.to_bytes(), ProfileChanged)),
    )
    reply = ask(session, "sam", "apply", ApplyRequest(text="red stuff goes top left"), ApplyReply)
    assert [(o.op, o.kind, o.key) for o in reply.operations] == [
        ("add", "placement", "placement:color=red")
    ]
    ask(session, "sam", "apply", ApplyRequest(text="call me Sam and I'm a lefty"), ApplyReply)
    correction = ApplyRequest(text="actually, from now on reds go bottom right")
    again = ask(session, "sam", "apply", correction, ApplyReply)
    assert [o.op for o in again.operations] == ["supersede"]
    none = ask(session, "sam", "apply", ApplyRequest(text="what is on the table?"), ApplyReply)
    assert none.operations == []
    view = ask(session, "sam", "get", GetRequest(), ProfileView)
    assert sorted(p.kind for p in view.preferences) == ["handedness", "name", "placement"]
    placement = next(p for p in view.preferences if p.kind == "placement")
    assert placement.value.target == Target(region="bottom_right")
    history = ask(session, "sam", "get", GetRequest(history=True), ProfileView)
    assert len(history.preferences) == 4
    found = ask(session, "sam", "retrieve",
                RetrieveRequest(instruction="tidy the red block",
                                scene=[SceneItem(name="small red cube", color="red")]),
                RetrieveReply)  # fmt: skip
    assert found.items[0].preference.id == placement.id
    assert any("red" in r for r in found.items[0].reasons)
    exported = ask(session, "sam", "export", ExportRequest(), ProfileExport)
    assert len(exported.preferences) == 4 and len(exported.messages) == 4
    counts = ask(session, "sam", "forget", ForgetRequest(), Counts)
    assert counts.rows["users"] == 1
    assert ask(session, "sam", "get", GetRequest(), ProfileView).preferences == []
    wait_until(lambda: [h.reason for h in heard][-1:] == ["forget"], 10)
    assert [h.reason for h in heard].count("apply") == 3
    sub.undeclare()


def test_no_call_returns_another_users_data(stack):
    session = stack.session
    ask(session, "alice", "apply", ApplyRequest(text="my favourite colour is blue"), ApplyReply)
    assert ask(session, "bob", "get", GetRequest(history=True), ProfileView).preferences == []
    assert ask(session, "bob", "export", ExportRequest(), ProfileExport).preferences == []
    found = ask(session, "bob", "retrieve", RetrieveRequest(instruction="my favourite"),
                RetrieveReply)  # fmt: skip
    assert found.items == []
    assert ask(session, "bob", "forget", ForgetRequest(), Counts).rows["users"] == 0
    assert len(ask(session, "alice", "get", GetRequest(), ProfileView).preferences) == 1


def test_malformed_requests_get_clear_errors_and_the_service_keeps_serving(stack):
    session = stack.session
    replies = list(session.get(keys.profiles("sam", "apply"), payload=b'{"text": 5}', timeout=10))
    error = json.loads(replies[0].err.payload.to_bytes())
    assert error["field"] == "$.text" and error["value"] == "5"
    replies = list(session.get(keys.profiles("sam", "get"), payload=b"not json", timeout=10))
    assert "not valid JSON" in json.loads(replies[0].err.payload.to_bytes())["error"]
    bad = Scenario(receptacles=["bin"], seen_placements=[["apple", "shelf"]], unseen_objects=["x"])
    with pytest.raises(ServiceError, match="receptacle 'shelf' is not in receptacles"):
        ask(session, "sam", "infer", InferRequest(scenarios=[bad]), InferReply)
    with pytest.raises(ServiceError, match="bad limit 0"):
        ask(session, "sam", "retrieve", RetrieveRequest(instruction="x", limit=0), RetrieveReply)
    good = Scenario(receptacles=["fridge", "toy box"],
                    seen_placements=[["apple", "fridge"], ["teddy bear", "toy box"]],
                    unseen_objects=["banana", "toy car"])  # fmt: skip
    answer = ask(session, "sam", "infer", InferRequest(scenarios=[good]), InferReply)
    assert answer.answers[0].placements == [["banana", "fridge"], ["toy car", "toy box"]]


WRITER = """
import sys
from bus import keys
from bus.preference_values import Placement, Subject, Target
from bus.profile_messages import ApplyReply, ApplyRequest, Operation
from bus.rpc import request
from bus.session import BusConfig, open_session
router, who, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
with open_session(BusConfig(router=router)) as session:
    for i in range(n):
        op = Operation(op="add", kind="placement", key=f"placement:object={who}-{i}",
                       value=Placement(subject=Subject(object=f"{who}-{i}"),
                                       target=Target(region="left")), words="w")
        request(session, keys.profiles("shared", "apply"),
                ApplyRequest(text=f"{who} {i}", operations=[op]), ApplyReply, timeout_s=30)
        print(i, flush=True)
"""


def _writer(procs, router, who, n):
    return procs.start([sys.executable, "-c", WRITER, router, who, str(n)])


def test_concurrent_writer_processes_lose_no_write(stack):
    writers = [_writer(stack.procs, stack.router, f"w{k}", 15) for k in range(4)]
    assert [w.wait(timeout=120) for w in writers] == [0, 0, 0, 0]
    view = ask(stack.session, "shared", "get", GetRequest(), ProfileView)
    assert len(view.preferences) == 60


def test_kill_9_during_writes_leaves_a_consistent_database(procs, session, router, db):
    service = _start(procs, db)
    _up(session)
    writer = _writer(procs, router, "k", 100_000)
    assert writer.stdout is not None
    done = threading.Event()

    def count() -> None:
        for line in writer.stdout:
            if int(line.split()[0]) >= 20:
                done.set()
                return

    threading.Thread(target=count, daemon=True).start()
    assert done.wait(60)
    os.killpg(service.pid, signal.SIGKILL)
    service.wait(timeout=10)
    writer.kill()
    with ProfileStore(db) as store:
        assert store.integrity_problems() == []
        written = len(store.preferences("shared"))
        assert written >= 20 and len(store.messages("shared")) == written


def test_profile_infer_cli_answers_one_scenario_and_a_list():
    scenario = {"receptacles": ["drawer", "closet"],
                "seen_placements": [["white shirt", "drawer"], ["black shirt", "closet"],
                                    ["white socks", "drawer"], ["black pants", "closet"]],
                "unseen_objects": ["black socks", "white pants"]}  # fmt: skip
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    run = subprocess.run(
        [sys.executable, "-m", "tabletalk", "profile", "infer", "--json"], cwd=REPO, env=env,
        input=json.dumps([scenario, scenario]), capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    answers = json.loads(run.stdout)
    want = {"placements": [["black socks", "closet"], ["white pants", "drawer"]]}
    assert answers == [want, want]
    bad = subprocess.run(
        [sys.executable, "-m", "tabletalk", "profile", "infer"], cwd=REPO, env=env,
        input='{"receptacles": []}', capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert bad.returncode == 1 and "bad scenario" in bad.stderr


def test_profile_show_import_forget_with_db(tmp_path):
    db = str(tmp_path / "cli.db")
    export = {"user": "x", "exported_at": 1.0, "history": [], "messages": ["hi"],
              "examples": [{"object": "apple", "place": "bowl"}],
              "preferences": [{"id": 1, "kind": "name", "key": "name", "value": {"name": "Jo"},
                               "words": "call me Jo", "source": "stated", "confidence": 1.0,
                               "valid_from": 1.0}]}  # fmt: skip

    def cli(*args, stdin=None):
        return subprocess.run(
            [sys.executable, "-m", "tabletalk", "profile", *args, "--user", "jo", "--db", db],
            cwd=REPO, input=stdin, capture_output=True, text=True, timeout=60,
        )  # fmt: skip

    assert cli("import", stdin=json.dumps(export)).returncode == 0
    shown = json.loads(cli("show", "--json").stdout)
    assert shown["preferences"][0]["value"] == {"kind": "name", "name": "Jo"}  # format 1 in
    broken = {**export, "preferences": [{**export["preferences"][0], "confidence": 1.5}]}
    refused = cli("import", "--replace", stdin=json.dumps(broken))
    assert refused.returncode == 1, refused.stderr  # refused as it is read, field named:
    assert "Expected `float` <= 1.0 (field $.preferences[0].confidence" in refused.stderr
    assert json.loads(cli("show", "--json").stdout) == shown  # nothing erased
    assert json.loads(cli("export").stdout)["messages"] == ["hi"]
    assert "users 1" in cli("forget").stdout
    assert json.loads(cli("show", "--json").stdout)["preferences"] == []
    missing = tmp_path / "no" / "such" / "x.db"  # issue 15: export made these folders
    for action, said in (("export", "no profile database at"), ("import", "no folder")):
        result = subprocess.run(
            [sys.executable, "-m", "tabletalk", "profile", action, "--user", "jo", "--db",
             str(missing)], cwd=REPO, input=json.dumps(export), capture_output=True, text=True,
            timeout=60,
        )  # fmt: skip
        assert result.returncode == 1 and said in result.stderr, result.stderr
    assert not (tmp_path / "no").exists()


def test_profiles_is_listed_by_doctor(stack):
    db = stack.db
    result = stack.procs.run(
        "--router", stack.router, "doctor", "--json", "--expect", "router,profiles"
    )
    report = json.loads(result.stdout)
    assert result.returncode == 0, report
    (service,) = [s for s in report["services"] if s["role"] == "profiles"]
    assert service["details"]["db"] == str(db) and "all-MiniLM-L6-v2" in service["details"]["model"]
