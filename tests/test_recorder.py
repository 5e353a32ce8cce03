"""`tabletalk record` and `up --rerun`: a real sim and router, the recorder writing a .rrd
that is read back here to find the scene, the camera frames, the chat and the plan."""

from __future__ import annotations

import json
import signal
import time

import zenoh
from rerun.chunk import RrdReader

from bus import keys
from bus.assistant_messages import AssistantEvent, ChatMessage
from bus.liveliness import list_alive
from bus.schema import encode
from bus.sim_client import SimClient
from bus.sim_messages import ResetRequest
from tabletalk import services
from tests.conftest import wait_until

UP_S = 30.0
STOP_S = 10.0


def _alive(session: zenoh.Session, role: str) -> bool:
    return any(live.role == role for live in list_alive(session))


def _read(path) -> tuple[dict[str, list], list[str]]:
    """Entity path → its record batches (non-static chunks), and the blueprint stores."""
    reader = RrdReader(path)
    found: dict[str, list] = {}
    for chunk in reader.stream():
        if not chunk.is_static:
            found.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return found, [b.application_id for b in reader.blueprints()]


def _column(batches: list, name: str) -> list:
    return [v for b in batches if name in b.schema.names for v in b.column(name).to_pylist()]


def _texts(batches: list) -> list[str]:
    return [t for row in _column(batches, "TextLog:text") for t in (row or [])]


def _event(seq: int, kind: str, **fields) -> AssistantEvent:
    return AssistantEvent(user="sam", message_id="m1", seq=seq, kind=kind, at=time.time(), **fields)


def _publish(session: zenoh.Session, key: str, message) -> None:
    session.put(key, encode(message), encoding=zenoh.Encoding(message.encoding()))


def test_keys_for_every_robot():
    assert keys.sim_all("obs") == "tt/sim/*/obs"
    assert keys.sim_camera_all() == "tt/sim/*/camera/*"
    assert keys.parse_sim("tt/sim/r2/obs") == ("r2", "obs")
    assert keys.parse_sim_camera(keys.sim_camera("r2", "top-seg")) == ("r2", "top-seg")
    for bad in ("tt/sim/r2/camera/top", "tt/model/step", "tt/sim//obs"):
        try:
            keys.parse_sim(bad)
        except ValueError:
            continue
        raise AssertionError(bad)


def test_recorder_writes_scene_camera_chat_and_plan(router, session, procs, tmp_path):
    path = tmp_path / "run.rrd"
    procs.tabletalk("sim", "--robot", "sim", "--publish-hz", "5", "--camera-hz", "2")
    recorder = procs.tabletalk("record", "--rerun", str(path))
    wait_until(lambda: _alive(session, "sim") and _alive(session, "recorder"), UP_S, 0.2)

    sim = SimClient(session, "sim")
    obs = sim.reset(ResetRequest(seed=3, objects=4))
    first = obs.objects[0].entity
    assert sim.skill(f"pick {first}").ok

    users_in = keys.assistant("sam", "in")
    events = keys.assistant("sam", "events")
    _publish(session, users_in, ChatMessage(text="hold the first block", message_id="m1"))
    session.put(events, b"not an event")  # skipped, not fatal
    for seq, (kind, fields) in enumerate([
        ("received", {"text": "picking it up"}),
        ("instruction", {"text": f"Pick up {first}."}),
        ("plan", {"plan": [f"pick {first}", f"place {first} at center"]}),
        ("step_started", {"step": f"pick {first}"}),
        ("step_finished", {"step": f"pick {first}", "ok": True}),
        ("step_finished", {"step": f"place {first} at center", "ok": False, "reason": "slipped"}),
        ("reply", {"text": "I dropped it, **sorry**."}),
    ]):  # fmt: skip
        _publish(session, events, _event(seq, kind, **fields))
    time.sleep(1.5)  # a camera frame or two, and the events through the router

    recorder.send_signal(signal.SIGTERM)
    assert recorder.wait(timeout=STOP_S) == 0
    log = recorder.stdout.read().decode()
    assert "skipped assistant event" in log and "recording closed" in log, log

    found, blueprints = _read(path)
    assert blueprints, "no blueprint in the recording"
    boxes = found["/world/sim/objects"]
    assert _column(boxes, "Boxes3D:centers") and _column(boxes, "Boxes3D:half_sizes")
    labels = [label for row in _column(boxes, "Boxes3D:labels") for label in row]
    assert any(label.startswith(first) for label in labels), labels
    assert any("held" in label for label in labels), "the picked object is shown held"
    assert "step" in boxes[0].schema.names and "wall" in boxes[0].schema.names
    assert _column(found["/world/sim/gripper"], "Points3D:positions")
    frames = _column(found["/world/sim/camera/top"], "EncodedImage:blob")
    assert frames and bytes(frames[0][0][:4]) == b"\x89PNG"
    chat = _texts(found["/chat/sam"])
    assert "sam: hold the first block" in chat and "robot: I dropped it, **sorry**." in chat
    plan = found["/plan/sam"]
    assert f"✗ place {first} at center: slipped" in _texts(plan)
    assert "WARN" in [v for row in _column(plan, "TextLog:level") for v in row]
    assert _texts(found["/model/sam"]) == [f"plan: pick {first} → place {first} at center"]


def test_up_with_rerun_adds_the_recorder(procs, tmp_path):
    assert "recorder" not in services.expected_roles()  # nothing is recorded unless asked
    path = tmp_path / "up.rrd"
    up = procs.tabletalk("up", "--headless", "--rerun", str(path))
    result = procs.run("doctor", "--json", "--expect", "router,recorder", "--wait", str(UP_S))
    report = json.loads(result.stdout)
    assert result.returncode == 0, report
    (recorder,) = [s for s in report["services"] if s["role"] == "recorder"]
    assert recorder["details"]["to"] == str(path)
    up.send_signal(signal.SIGTERM)
    up.wait(timeout=STOP_S)
    assert RrdReader(path).recordings(), "the recording has no data store"


def test_record_needs_somewhere_to_record(procs):
    assert procs.run("record", "--help").returncode == 0
    result = procs.run("record")
    assert result.returncode != 0 and "give --rerun PATH.rrd, --spawn, or both" in result.stderr
