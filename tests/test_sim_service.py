"""The sim host over a real router: scenes, skills, publications and bad requests."""

from __future__ import annotations

import io
import json
import threading

import pytest
import zenoh
from PIL import Image

from bus import keys
from bus.liveliness import LiveService, list_alive
from bus.rpc import ServiceError, request
from bus.schema import MAX_REQUEST_BYTES, decode, encode
from bus.sim_client import DisturbanceRefused, SceneRefused, SimClient, SkillRefused
from bus.sim_messages import (
    CameraMeta,
    Disturbance,
    Frame,
    FrameRequest,
    Observation,
    ResetRequest,
    Scene,
    SceneObject,
)
from tests.conftest import wait_until

ROBOT = "t1"


@pytest.fixture
def sim(procs, session) -> SimClient:
    procs.tabletalk("sim", "--robot", ROBOT, "--publish-hz", "5", "--camera-hz", "2",
                    "--camera-size", "64")  # fmt: skip
    wait_until(lambda: LiveService("sim", ROBOT) in list_alive(session), 30)
    return SimClient(session, ROBOT)


def test_reset_pick_and_state(sim):
    obs = sim.reset(ResetRequest(seed=1, objects=5))
    assert [o.entity for o in obs.objects] == [f"<obj_{i}>" for i in range(1, 6)]
    result = sim.skill("pick <obj_1>")
    assert result.ok, result.reason
    state = sim.state()
    assert next(o for o in state.objects if o.id == 1).in_gripper
    assert state.gripper.holding == 1 and state.step == 1


def test_same_seed_same_scene(sim):
    a = sim.reset(ResetRequest(seed=7, objects=4))
    b = sim.reset(ResetRequest(seed=7, objects=4))
    assert [o.position for o in a.objects] == [o.position for o in b.objects]


def test_bad_requests_get_clear_errors_and_the_sim_keeps_serving(sim):
    sim.reset(ResetRequest(seed=1, objects=3))
    with pytest.raises(SkillRefused, match=r"unknown object <obj_9>"):
        sim.skill("pick <obj_9>")
    with pytest.raises(SkillRefused, match=r"unknown skill 'teleport'"):
        sim.skill("teleport <obj_1>")
    with pytest.raises(SceneRefused, match="cannot build a scene of 200 objects"):
        sim.reset(ResetRequest(objects=200))
    overlapping = Scene(
        objects=[
            SceneObject(color="red", position=[0.0, 0.0]),
            SceneObject(color="blue", position=[0.005, 0.0]),
        ]
    )
    with pytest.raises(SceneRefused, match="bad scene"):
        sim.reset(ResetRequest(scene=overlapping))
    with pytest.raises(SceneRefused, match="bad scene"):
        sim.reset(ResetRequest(scene=Scene(objects=[SceneObject(color="plaid")])))
    assert len(sim.state().objects) == 3  # the world is as it was


def test_malformed_payload_names_the_field(sim, session):
    replies = list(session.get(keys.sim(ROBOT, "reset"), payload=b'{"objects": "many"}', timeout=5))
    error = json.loads(replies[0].err.payload.to_bytes())
    assert error["field"] == "$.objects" and error["value"] == "'many'"
    assert sim.state().robot == ROBOT


def test_observation_published_after_each_skill(sim, session):
    seen: list[Observation] = []
    got = threading.Event()

    def on_obs(sample: zenoh.Sample) -> None:
        seen.append(decode(sample.payload.to_bytes(), Observation))
        got.set()

    with session.declare_subscriber(keys.sim(ROBOT, "obs"), on_obs):
        sim.reset(ResetRequest(seed=2, objects=3))
        sim.skill("pick <obj_2>")
        wait_until(lambda: any(o.step == 1 for o in seen), 5)


def test_camera_frames_are_pngs_with_meta(sim, session):
    frames: list[tuple[bytes, bytes]] = []
    key = keys.sim_camera(ROBOT, "top")
    with session.declare_subscriber(key, lambda s: frames.append(
            (s.payload.to_bytes(), s.attachment.to_bytes()))):  # fmt: skip
        wait_until(lambda: frames, 10)
    png, attachment = frames[0]
    meta = decode(attachment, CameraMeta)
    image = Image.open(io.BytesIO(png))
    assert image.size == (64, 64) == (meta.width, meta.height)
    assert len(set(image.getdata())) > 10  # a scene, not a blank frame


def test_disturbance_moves_an_object(sim, session):
    sim.reset(ResetRequest(seed=3, objects=3))
    obs = sim.disturb(Disturbance(object=1, kind="move", to=[-0.25, 0.15]))
    moved = next(o for o in obs.objects if o.id == 1)
    assert abs(moved.position[0] + 0.25) < 0.1 and abs(moved.position[1] - 0.15) < 0.1
    assert obs.disturbances == 1
    session.put(keys.sim(ROBOT, "disturb"), encode(Disturbance(object=99, to=[0, 0])))
    session.put(keys.sim(ROBOT, "disturb"), b"not json")
    assert sim.state().disturbances == 1  # garbage ignored, the sim still serves


def test_garbage_that_froze_the_sim_is_refused_and_it_keeps_serving(sim, session):
    """Issue 15's probe: a deeply nested publication on disturb killed the disturbance
    worker (RecursionError), its queue filled and the sim stopped answering; an empty
    payload on reset reset the scene; a 1e6 m/s push sent an object 530 km away."""
    sim.reset(ResetRequest(seed=3, objects=3))
    before = sim.state()
    deep = b'{"object": 1, "to": ' + b"[" * 200_000 + b"]" * 200_000 + b"}"
    for _ in range(3):
        session.put(keys.sim(ROBOT, "disturb"), deep)
    session.put(keys.sim(ROBOT, "disturb"), b"")
    with pytest.raises(DisturbanceRefused):
        sim.disturb(Disturbance(object=1, kind="push", impulse=[1e6, 0.0]))
    moved = sim.disturb(Disturbance(object=1, kind="move", to=[-0.25, 0.15]))  # still served
    assert moved.disturbances == before.disturbances + 1
    assert all(abs(o.position[0]) < 1 and abs(o.position[1]) < 1 for o in moved.objects)
    for payload in (b"", b" " * (MAX_REQUEST_BYTES + 1)):
        (reply,) = list(session.get(keys.sim(ROBOT, "reset"), payload=payload, timeout=5))
        error = json.loads(reply.err.payload.to_bytes())["error"]
        assert "empty payload" in error or "at most 65536" in error, error
    after = sim.state()
    assert [o.position for o in after.objects] == [o.position for o in moved.objects]


def test_cli_state_json_shape(sim, procs):
    procs.run("sim", "--robot", ROBOT, "reset", "--objects", "4", "--seed", "1")
    result = procs.run("sim", "--robot", ROBOT, "do", "pick <obj_1>")
    assert result.returncode == 0, result.stderr
    state = json.loads(procs.run("sim", "--robot", ROBOT, "state", "--json").stdout)
    first = state["objects"][0]
    for field in ("id", "entity", "name", "color", "shape", "category", "size", "position",
                  "resting_on", "in_gripper"):  # fmt: skip
        assert field in first
    assert first["in_gripper"] is True and len(first["position"]) == 3
    assert set(state["regions"]) >= {"top_left", "center", "bottom_right"}
    assert "holding" in state["gripper"]


def test_cli_errors_are_plain(sim, procs):
    result = procs.run("sim", "--robot", ROBOT, "do", "pick <obj_42>")
    assert result.returncode == 1 and "unknown object <obj_42>" in result.stderr
    assert "Traceback" not in result.stderr
    missing = procs.run("sim", "--robot", ROBOT, "reset", "--scene", "/no/such/scene.json")
    assert missing.returncode != 0 and "cannot read scene file" in missing.stderr


def test_frame_request_renders_the_current_state_and_refuses_bad_sizes(sim, session):
    sim.reset(ResetRequest(seed=2, objects=3))
    frame = sim.frame(48)
    assert frame.shape == (48, 48, 3) and frame.dtype.name == "uint8" and frame.std() > 0
    with pytest.raises(ServiceError, match="bad frame size 4"):
        request(session, keys.sim(ROBOT, "frame"), FrameRequest(size=4), Frame,
                service="sim", timeout_s=5)  # fmt: skip
    with pytest.raises(ServiceError, match="unknown camera 'side'"):
        request(session, keys.sim(ROBOT, "frame"), FrameRequest(camera="side"), Frame,
                service="sim", timeout_s=5)  # fmt: skip
    assert sim.frame(16).shape == (16, 16, 3)  # still serving
