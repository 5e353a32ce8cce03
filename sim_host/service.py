"""`tabletalk sim`: one MuJoCo world on the bus.

Queryables ``reset``, ``skill`` and ``state`` under ``tt/sim/<robot>/``; the observation is
published after every skill and at a set rate, camera frames on their own keys; outside
disturbances arrive on a subscription. One lock guards the physics: requests are served in
arrival order, and a bad request gets an error reply while the world stays as it was.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from typing import TypeVar

import msgspec
import numpy as np
import zenoh

from bus import keys
from bus.images import to_png
from bus.node import ServiceNode
from bus.rpc import RequestRejected, serve
from bus.schema import DecodeFailure, decode_request, encode
from bus.session import BusConfig
from bus.sim_client import WorldChanged
from bus.sim_messages import (
    CameraMeta,
    Disturbance,
    Frame,
    FrameRequest,
    Observation,
    ResetRequest,
    SkillRequest,
    SkillResult,
    StateRequest,
)
from sim_host import constants as C
from sim_host.env import TabletopEnv

log = logging.getLogger(__name__)
CAMERA = "top"
DISTURB_QUEUE = 64
MIN_FRAME, MAX_FRAME = 16, 1024  # frame request sizes, pixels
T = TypeVar("T")


@dataclass(frozen=True)
class SimConfig:
    robot: str = "sim"
    publish_hz: float = 2.0  # observation heartbeat; 0 turns it off
    camera_hz: float = 1.0  # camera frames; 0 turns them off
    camera_size: int = 128  # square frames, pixels
    seed: int = 0  # the first scene
    objects: int = 5

    def __post_init__(self) -> None:
        keys.sim(self.robot, "obs")  # refuses a robot id that would break the key space
        for name in ("publish_hz", "camera_hz"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"bad {name} {value!r}: must be >= 0")
        if not MIN_FRAME <= self.camera_size <= MAX_FRAME:
            raise ValueError(
                f"bad camera size {self.camera_size}: use {MIN_FRAME}..{MAX_FRAME} pixels"
            )


class SimServer:
    """The world and everything that touches it, on one physics thread.

    MuJoCo's GL context belongs to the thread that made it, and the physics must see one
    request at a time, so every call is queued to a single worker thread.
    """

    def __init__(self, config: SimConfig) -> None:
        self.config = config
        self._jobs: queue.Queue[tuple[Callable[[], object], Future]] = queue.Queue()
        threading.Thread(target=self._work, name="physics", daemon=True).start()
        self.env: TabletopEnv = self._call(lambda: TabletopEnv(config.robot))
        self._call(lambda: self.env.reset(seed=config.seed, n_objects=config.objects))
        self.disturbances = 0

    def _work(self) -> None:
        while True:
            job, future = self._jobs.get()
            try:
                future.set_result(job())
            except BaseException as error:
                future.set_exception(error)

    def _call(self, job: Callable[[], T]) -> T:
        future: Future = Future()
        self._jobs.put((job, future))
        return future.result()

    def _observation(self) -> Observation:
        return msgspec.structs.replace(self.env.observe(), disturbances=self.disturbances)

    def reset(self, request: ResetRequest) -> Observation:
        if request.scene is None and not 1 <= request.objects <= C.MAX_OBJECTS:
            raise RequestRejected(
                f"cannot build a scene of {request.objects} objects (1 to {C.MAX_OBJECTS})",
                field="$.objects", value=request.objects,
            )  # fmt: skip

        def job() -> Observation:
            self.env.reset_request(request)
            self.disturbances = 0
            return self._observation()

        try:
            return self._call(job)
        except ValueError as error:
            raise RequestRejected(f"bad scene: {error}") from None

    def skill(self, request: SkillRequest) -> SkillResult:
        def job() -> SkillResult:
            try:
                result = self.env.do(request.text, request.world)
            except WorldChanged as changed:  # the client tells it apart by the field
                raise RequestRejected(str(changed), field="$.world", value=request.world) from None
            return msgspec.structs.replace(result, observation=self._observation())

        try:
            return self._call(job)
        except ValueError as error:
            raise RequestRejected(
                f"bad skill: {error}", field="$.text", value=request.text
            ) from None

    def state(self, _request: StateRequest) -> Observation:
        return self._call(self._observation)

    def disturb(self, disturbance: Disturbance) -> Observation:
        def job() -> Observation:
            self.env.disturb(disturbance)
            self.disturbances += 1
            return self._observation()

        return self._call(job)

    def frame(self, request: FrameRequest) -> Frame:
        if not MIN_FRAME <= request.size <= MAX_FRAME:
            raise RequestRejected(f"bad frame size {request.size}: use {MIN_FRAME}..{MAX_FRAME}",
                                  field="$.size", value=request.size)  # fmt: skip

        def job() -> Frame:
            rgb, _ = self.env.render(request.size, request.size, request.camera, segmentation=False)
            return Frame(self.env.steps, rgb.shape[1], rgb.shape[0], to_png(rgb))

        try:
            return self._call(job)
        except ValueError as error:
            raise RequestRejected(str(error), field="$.camera", value=request.camera) from None

    def frames(self) -> tuple[Observation, np.ndarray, np.ndarray]:
        size = self.config.camera_size

        def job() -> tuple[Observation, np.ndarray, np.ndarray]:
            rgb, seg = self.env.render(size, size, CAMERA)
            return self._observation(), rgb, seg

        return self._call(job)


def publish_frames(session: zenoh.Session, server: SimServer) -> None:
    obs, rgb, seg = server.frames()
    robot = server.config.robot
    for kind, name, pixels in (("rgb", CAMERA, rgb), ("segmentation", f"{CAMERA}-seg", seg)):
        meta = CameraMeta(
            robot=robot, camera=name, step=obs.step, sim_time=obs.sim_time,
            width=pixels.shape[1], height=pixels.shape[0], kind=kind,
        )  # fmt: skip
        # segmentation: object id per pixel, 0 background, 255 the gripper
        image = pixels if kind == "rgb" else np.where(pixels < 0, 255, pixels).astype(np.uint8)
        session.put(
            keys.sim_camera(robot, name), to_png(image), encoding=zenoh.Encoding.IMAGE_PNG,
            attachment=encode(meta),
        )  # fmt: skip


def main(bus: BusConfig, config: SimConfig) -> None:
    server = SimServer(config)
    robot = config.robot
    details = {"robot": robot, "objects": str(server.env.n_objects)}
    with ServiceNode("sim", bus, service_id=robot, details=details) as node:
        session = node.session
        publisher = session.declare_publisher(keys.sim(robot, "obs"))

        def announce(obs: Observation) -> None:
            publisher.put(encode(obs), encoding=zenoh.Encoding(obs.encoding()))

        def on_reset(request: ResetRequest) -> Observation:
            obs = server.reset(request)
            announce(obs)
            return obs

        def on_skill(request: SkillRequest) -> SkillResult:
            result = server.skill(request)
            announce(result.observation)
            return result

        disturbs = session.declare_subscriber(
            keys.sim(robot, "disturb"), zenoh.handlers.FifoChannel(DISTURB_QUEUE)
        )

        def apply_disturbances() -> None:
            for sample in disturbs:
                try:
                    disturbance = decode_request(
                        sample.payload.to_bytes(), Disturbance, str(sample.encoding)
                    )
                    announce(server.disturb(disturbance))
                except (DecodeFailure, ValueError) as error:
                    log.warning("ignored a disturbance: %s", error)
                except Exception:  # this worker must outlive any publication
                    log.exception("a disturbance failed; the sim goes on")

        def heartbeat() -> None:
            period = 1.0 / config.publish_hz if config.publish_hz else None
            camera_period = 1.0 / config.camera_hz if config.camera_hz else None
            next_obs = next_frame = 0.0
            clock = 0.0
            tick = min(p for p in (period, camera_period, 0.5) if p)
            while not node.stop.wait(tick):
                clock += tick
                if period and clock >= next_obs:
                    announce(server.state(StateRequest()))
                    next_obs = clock + period
                if camera_period and clock >= next_frame:
                    try:
                        publish_frames(session, server)
                    except Exception as error:
                        log.warning("camera off: %s", error)
                        camera_period = None
                    next_frame = clock + (camera_period or 0)

        threading.Thread(target=apply_disturbances, name="disturbances", daemon=True).start()
        threading.Thread(target=heartbeat, name="heartbeat", daemon=True).start()
        with (
            serve(session, keys.sim(robot, "reset"), ResetRequest, on_reset, service=node.name),
            serve(session, keys.sim(robot, "skill"), SkillRequest, on_skill, service=node.name),
            serve(session, keys.sim(robot, "state"), StateRequest, server.state, service=node.name),
            serve(session, keys.sim(robot, "frame"), FrameRequest, server.frame, service=node.name),
        ):
            log.info("sim %s ready: %d objects", robot, server.env.n_objects)
            node.wait()
        disturbs.undeclare()
