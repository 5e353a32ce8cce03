"""`tabletalk record`: one rerun recording of what the sim, the model and the assistant do.

A service on the bus only (it imports nothing of sim_host, model_host or agents). It listens
to every robot's observations and camera frames and to every user's conversation, and logs:

- ``world/<robot>/objects``: the objects as 3D boxes (colour from the object's colour name,
  label ``<obj_2> red cube``), ``world/<robot>/gripper`` as a point, ``world/<robot>/regions``
  the table's named regions (static);
- ``world/<robot>/camera/<name>``: each camera frame as an encoded PNG;
- ``chat/<user>``: what the person said and the assistant's replies;
- ``plan/<user>``: intent, instruction, steps started / finished (WARN when one failed),
  explanation, status, errors and the end of the turn;
- ``model/<user>``: the steps the model host chose (the ``plan`` events).

Everything is on the ``step`` timeline (the sim's step: skills since the last reset; text
logs take the latest step seen) and on ``wall`` (unix time). The blueprint puts the 3D scene
and the camera views on the left and the chat, plan and model logs on the right; it is sent
again when a new robot or camera appears.

Zenoh callbacks only queue samples (FIFO channels); each subscriber is read on its own thread,
and the recording is flushed when the service stops (SIGINT/SIGTERM), so the .rrd is whole.
"""

from __future__ import annotations

import logging
import shutil
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import msgspec
import zenoh

from bus import keys
from bus.assistant_messages import AssistantEvent, ChatMessage
from bus.node import ServiceNode
from bus.schema import DecodeFailure, decode
from bus.session import BusConfig
from bus.sim_messages import CameraMeta, Observation

log = logging.getLogger(__name__)
APP_ID = "tabletalk"
STEP, WALL = "step", "wall"
QUEUE = 256
JOIN_S = 2.0
VIEWER_PORT = 9876  # rerun's default
FLUSH_S = 2.0  # the supervisor's stop grace is 3 s
# object colour names → sRGB (the sim's palette, sim_host/catalog.py, in 0-255)
COLORS: dict[str, tuple[int, int, int]] = {
    "red": (217, 31, 31),
    "green": (38, 166, 51),
    "blue": (38, 77, 217),
    "yellow": (242, 217, 26),
    "white": (242, 242, 242),
    "black": (20, 20, 20),
    "purple": (140, 51, 179),
    "orange": (250, 128, 20),
    "pink": (242, 140, 179),
    "brown": (128, 77, 38),
    "gray": (140, 140, 148),
    "grey": (140, 140, 148),
}
UNKNOWN_COLOR = (200, 200, 200)
GRIPPER_COLOR = (60, 60, 64)
# event kind → (log, level); "plan" goes to the model's log, "scene" to the world
CHAT_KINDS = {"received": "DEBUG", "reply": "INFO"}
PLAN_KINDS = {"intent": "DEBUG", "instruction": "INFO", "step_started": "INFO",
              "step_finished": "INFO", "explanation": "INFO", "status": "INFO",
              "error": "ERROR", "done": "INFO"}  # fmt: skip


@dataclass(frozen=True)
class RecordConfig:
    path: Path | None = None  # the .rrd file to write
    spawn: bool = False  # also stream to a rerun viewer started here
    application_id: str = APP_ID

    def __post_init__(self) -> None:
        if self.path is None and not self.spawn:
            raise ValueError("nothing to record to: give --rerun PATH.rrd, --spawn, or both")
        if self.path is not None and self.path.is_dir():
            raise ValueError(f"--rerun {self.path} is a folder: give the .rrd file to write")


def blueprint(cameras: dict[str, list[str]]):
    """Scene (3D) and cameras (2D) on the left, chat / plan / model logs on the right."""
    import rerun.blueprint as rrb

    hidden = [f"- /world/{robot}/camera/**" for robot in sorted(cameras)]
    scene = rrb.Spatial3DView(name="scene", origin="/world", contents=["+ /world/**", *hidden])
    views = [
        rrb.Spatial2DView(name=f"{robot} {camera}", origin=f"/world/{robot}/camera/{camera}")
        for robot in sorted(cameras)
        for camera in sorted(cameras[robot])
    ]
    left = rrb.Vertical(scene, rrb.Horizontal(*views), row_shares=[3, 1]) if views else scene
    logs = rrb.Vertical(
        rrb.TextLogView(name="chat", origin="/chat"),
        rrb.TextLogView(name="plan", origin="/plan"),
        rrb.TextLogView(name="model", origin="/model"),
        row_shares=[2, 2, 1],
    )
    return rrb.Blueprint(rrb.Horizontal(left, logs, column_shares=[3, 2]), collapse_panels=True)


def open_recording(config: RecordConfig):
    """A recording stream with its sinks (file and/or a spawned viewer) and the blueprint.

    Call before any Zenoh session is opened: spawning the viewer starts a process."""
    import rerun as rr

    recording = rr.RecordingStream(config.application_id)
    sinks = []
    if config.spawn:
        port = VIEWER_PORT
        # the viewer beside this interpreter (a venv's bin/) when PATH does not name one
        beside = Path(sys.executable).parent / "rerun"
        viewer = shutil.which("rerun") or (str(beside) if beside.exists() else None)
        rr.spawn(port=port, connect=False, executable_path=viewer, recording=recording)
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"))
    if config.path is not None:
        config.path.parent.mkdir(parents=True, exist_ok=True)
        sinks.append(rr.FileSink(str(config.path)))
    recording.set_sinks(*sinks, default_blueprint=blueprint({}))
    recording.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    return recording


def _label(obj) -> str:
    held = " (held)" if obj.in_gripper else ""
    return f"{obj.entity} {obj.name}{held}"


class Recorder:
    """Turns bus messages into rerun log calls; thread-safe, never raises on bad data."""

    def __init__(self, recording) -> None:
        self.rec = recording
        self._lock = threading.Lock()
        self.step = 0  # the latest sim step seen, for logs that carry none
        self.cameras: dict[str, list[str]] = {}
        self._regions_logged: set[str] = set()
        self.counts = {"observations": 0, "frames": 0, "events": 0, "messages": 0, "skipped": 0}

    def _at(self, step: int, wall: float) -> None:
        self.rec.set_time(STEP, sequence=step)
        self.rec.set_time(WALL, timestamp=wall)

    def _see(self, robot: str, camera: str | None = None) -> None:
        """Send the blueprint again when a robot or camera shows up for the first time."""
        known = self.cameras.get(robot)
        if known is not None and (camera is None or camera in known):
            return
        self.cameras.setdefault(robot, [])
        if camera is not None:
            self.cameras[robot].append(camera)
        self.rec.send_blueprint(blueprint(self.cameras), make_active=True, make_default=True)

    # the world ------------------------------------------------------------------------------
    def observation(self, robot: str, obs: Observation, wall: float | None = None) -> None:
        import rerun as rr

        with self._lock:
            self._see(robot)
            self.step = obs.step
            self._at(obs.step, time.time() if wall is None else wall)
            base = f"world/{robot}"
            if robot not in self._regions_logged and obs.regions:
                self._regions_logged.add(robot)
                names = sorted(obs.regions)
                points = [[*obs.regions[n][:2], 0.0] for n in names]
                self.rec.log(f"{base}/regions", rr.Points3D(points, labels=names, radii=0.004,
                             colors=[(120, 120, 120)]), static=True)  # fmt: skip
            objects = obs.objects
            self.rec.log(
                f"{base}/objects",
                rr.Boxes3D(
                    centers=[o.position for o in objects],
                    half_sizes=[o.half_extents for o in objects],
                    rotation_axis_angles=[
                        rr.RotationAxisAngle(axis=[0, 0, 1], radians=o.yaw) for o in objects
                    ],
                    colors=[COLORS.get(o.color, UNKNOWN_COLOR) for o in objects],
                    labels=[_label(o) for o in objects],
                    fill_mode="solid",
                ),
            )
            g = obs.gripper
            held = f", holding {_entity(obs, g.holding)}" if g.holding is not None else ""
            state = "closed" if g.closed else f"open {g.opening * 100:.1f} cm"
            self.rec.log(
                f"{base}/gripper",
                rr.Points3D([g.position], radii=0.01, colors=[GRIPPER_COLOR],
                            labels=[f"gripper ({state}{held})"]),
            )  # fmt: skip
            self.counts["observations"] += 1

    def frame(self, robot: str, camera: str, png: bytes, meta: CameraMeta | None,
              wall: float | None = None) -> None:  # fmt: skip
        import rerun as rr

        with self._lock:
            self._see(robot, camera)
            step = meta.step if meta is not None else self.step
            self._at(step, time.time() if wall is None else wall)
            self.rec.log(
                f"world/{robot}/camera/{camera}",
                rr.EncodedImage(contents=png, media_type="image/png"),
            )
            self.counts["frames"] += 1

    # the conversation -----------------------------------------------------------------------
    def message(self, user: str, message: ChatMessage, wall: float | None = None) -> None:
        import rerun as rr

        with self._lock:
            self._at(self.step, message.sent_at or (time.time() if wall is None else wall))
            self.rec.log(f"chat/{user}", rr.TextLog(f"{user}: {message.text}", level="INFO"))
            self.counts["messages"] += 1

    def event(self, user: str, event: AssistantEvent) -> None:
        import rerun as rr

        if event.observation is not None:
            self.observation(event.observation.robot, event.observation, wall=event.at or None)
        with self._lock:
            self._at(self.step, event.at or time.time())
            self.counts["events"] += 1
            if event.kind in CHAT_KINDS:
                text = event.text if event.kind == "reply" else f"({event.text})"
                if event.text:
                    line = rr.TextLog(f"robot: {text}", level=CHAT_KINDS[event.kind])
                    self.rec.log(f"chat/{user}", line)
                return
            if event.kind == "plan":
                text = " → ".join(event.plan) if event.plan else "(no steps)"
                self.rec.log(f"model/{user}", rr.TextLog(f"plan: {text}", level="INFO"))
                return
            if event.kind in PLAN_KINDS:
                level = PLAN_KINDS[event.kind]
                if event.kind == "step_finished" and event.ok is False:
                    level = "WARN"
                self.rec.log(f"plan/{user}", rr.TextLog(_plan_line(event), level=level))

    def skipped(self, what: str, error: Exception) -> None:
        with self._lock:
            self.counts["skipped"] += 1
        log.warning("skipped %s: %s", what, error)


def _entity(obs: Observation, object_id: int) -> str:
    return next((o.entity for o in obs.objects if o.id == object_id), f"#{object_id}")


def _plan_line(event: AssistantEvent) -> str:
    kind = event.kind
    if kind == "step_started":
        return f"→ {event.step}"
    if kind == "step_finished":
        mark = "✓" if event.ok else "✗"
        return f"{mark} {event.step}" + (f": {event.reason}" if event.reason else "")
    if kind == "done" and event.summary is not None:
        s = event.summary
        outcome = {True: "succeeded", False: "failed", None: "nothing to judge"}[s.success]
        return f"done: {outcome}, {len(s.executed)} steps in {s.elapsed_s:.1f} s"
    return f"{kind}: {event.text}" if event.text else kind


# the service --------------------------------------------------------------------------------
def _reader(name: str, subscriber, handle: Callable[[zenoh.Sample], None], recorder: Recorder):
    def loop() -> None:
        for sample in subscriber:  # ends when the subscriber is undeclared
            try:
                handle(sample)
            except (DecodeFailure, ValueError, msgspec.MsgspecError) as error:
                recorder.skipped(f"{name} on {sample.key_expr}", error)
            except Exception as error:  # a bad payload must never stop the recording
                recorder.skipped(f"{name} on {sample.key_expr} ({type(error).__name__})", error)

    thread = threading.Thread(target=loop, name=f"record-{name}", daemon=True)
    thread.start()
    return thread


def subscribe(session: zenoh.Session, recorder: Recorder) -> list[tuple[object, threading.Thread]]:
    """Declare the subscribers and start their reader threads."""

    def on_obs(sample: zenoh.Sample) -> None:
        robot, _ = keys.parse_sim(str(sample.key_expr))
        obs = decode(sample.payload.to_bytes(), Observation, str(sample.encoding))
        recorder.observation(robot, obs)

    def on_frame(sample: zenoh.Sample) -> None:
        robot, camera = keys.parse_sim_camera(str(sample.key_expr))
        meta = None
        if sample.attachment is not None:
            meta = decode(sample.attachment.to_bytes(), CameraMeta)
        recorder.frame(robot, camera, sample.payload.to_bytes(), meta)

    def on_in(sample: zenoh.Sample) -> None:
        user, _ = keys.parse_assistant(str(sample.key_expr))
        message = decode(sample.payload.to_bytes(), ChatMessage, str(sample.encoding))
        recorder.message(user, message)

    def on_event(sample: zenoh.Sample) -> None:
        user, _ = keys.parse_assistant(str(sample.key_expr))
        event = decode(sample.payload.to_bytes(), AssistantEvent, str(sample.encoding))
        recorder.event(user, event)

    readers = []
    for name, key, handle in (
        ("observation", keys.sim_all("obs"), on_obs),
        ("camera frame", keys.sim_camera_all(), on_frame),
        ("chat message", keys.assistant_all("in"), on_in),
        ("assistant event", keys.assistant_all("events"), on_event),
    ):
        subscriber = session.declare_subscriber(key, zenoh.handlers.FifoChannel(QUEUE))
        readers.append((subscriber, _reader(name, subscriber, handle, recorder)))
    return readers


def main(bus: BusConfig, config: RecordConfig) -> None:
    recording = open_recording(config)  # before the session: --spawn starts a process
    recorder = Recorder(recording)
    where = ", ".join(
        [*([str(config.path)] if config.path else []), *(["a viewer"] if config.spawn else [])]
    )
    details = {"to": where}
    try:
        with ServiceNode("recorder", bus, details=details) as node:
            readers = subscribe(node.session, recorder)
            log.info("recording to %s", where)
            try:
                node.wait()
            finally:
                for subscriber, _ in readers:
                    subscriber.undeclare()
                for _, thread in readers:
                    thread.join(timeout=JOIN_S)
    finally:
        try:
            recording.flush(timeout_sec=FLUSH_S)
        except Exception as error:  # a viewer that went away must not lose the file
            log.warning("flush: %s", error)
        recording.disconnect()
        counts = ", ".join(f"{n} {k}" for k, n in recorder.counts.items())
        log.info("recording closed (%s): %s", where, counts)
