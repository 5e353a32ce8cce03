"""The app's link to the bus. Everything that touches Zenoh runs on the bridge's own threads
or in the app's thread workers; what arrives is handed to the app as Textual messages
(``App.post_message`` is thread-safe), so no bus callback ever touches a widget."""

from __future__ import annotations

import queue
import threading
import time
from dataclasses import dataclass

import zenoh
from textual.app import App
from textual.message import Message as UIMessage

from bus import keys
from bus.assistant_messages import AssistantEvent
from bus.chat import ChatClient
from bus.images import rgb_from_png
from bus.liveliness import LiveService, list_alive, watch_alive
from bus.messages import Ping, ServiceInfo
from bus.node import open_session_retrying
from bus.profile_messages import ApplyReply, Operation, Preference, ProfileView
from bus.profiles_client import ProfilesClient
from bus.rpc import RequestFailed, request
from bus.schema import DecodeFailure, decode
from bus.session import BusConfig
from bus.sim_client import SceneRefused, SimClient
from bus.sim_messages import Observation, ResetRequest
from bus.timeouts import INFO_TIMEOUT_S

CAMERA = "top"
CLOSE_TIMEOUT_S = 5.0
CONNECT_WAIT_S = 30.0


class Connected(UIMessage):
    def __init__(self, router: str) -> None:
        super().__init__()
        self.router = router


class ChatEvent(UIMessage):
    def __init__(self, event: AssistantEvent) -> None:
        super().__init__()
        self.event = event


class SceneUpdate(UIMessage):
    def __init__(self, observation: Observation) -> None:
        super().__init__()
        self.observation = observation


class CameraFrame(UIMessage):
    def __init__(self, rgb) -> None:
        super().__init__()
        self.rgb = rgb  # (H, W, 3) uint8, the sim's top camera


class ServiceChange(UIMessage):
    def __init__(self, service: LiveService, alive: bool) -> None:
        super().__init__()
        self.service = service
        self.alive = alive


class ProfileChange(UIMessage):
    def __init__(self, user: str) -> None:
        super().__init__()
        self.user = user


@dataclass
class Subscriptions:
    chat: ChatClient
    observations: zenoh.Subscriber
    profile: zenoh.Subscriber
    camera: zenoh.Subscriber


class Bridge:
    def __init__(self, app: App, config: BusConfig, user: str, robot: str) -> None:
        self.app = app
        self.config = config
        self.user = user
        self.robot = robot
        self.stop = threading.Event()
        self.ready = threading.Event()
        self.session: zenoh.Session | None = None
        self._subs: Subscriptions | None = None
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._pumps: list[threading.Thread] = []

    # lifecycle ----------------------------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="tui-bridge", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        session = open_session_retrying(self.config, self.stop)
        if session is None:
            return
        with session:
            self.session = session
            with watch_alive(session, lambda s, a: self.app.post_message(ServiceChange(s, a))):
                self._subscribe()
                self.ready.set()
                self.app.post_message(Connected(self.config.router))
                self.stop.wait()
                self._unsubscribe()

    def close(self) -> None:
        """Stop and wait: subscribers undeclared, the session closed, every thread ended
        (a thread left inside Zenoh at interpreter exit aborts the process)."""
        self.stop.set()
        if self._thread is not None:
            self._thread.join(timeout=CLOSE_TIMEOUT_S)
        for thread in self._pumps:
            thread.join(timeout=CLOSE_TIMEOUT_S)

    def _subscribe(self) -> None:
        assert self.session is not None
        session = self.session
        with self._lock:
            chat = ChatClient(session, self.user, self.robot)
            obs = session.declare_subscriber(
                keys.sim(self.robot, "obs"), zenoh.handlers.RingChannel(4)
            )
            prof = session.declare_subscriber(
                keys.profiles_changed(self.user), zenoh.handlers.FifoChannel(64)
            )
            cam = session.declare_subscriber(
                keys.sim_camera(self.robot, CAMERA), zenoh.handlers.RingChannel(2)
            )
            self._subs = Subscriptions(chat, obs, prof, cam)
        self._pumps = [
            threading.Thread(target=self._pump_chat, args=(chat,), daemon=True),
            threading.Thread(target=self._pump_obs, args=(obs,), daemon=True),
            threading.Thread(target=self._pump_profile, args=(prof, self.user), daemon=True),
            threading.Thread(target=self._pump_camera, args=(cam,), daemon=True),
        ]
        for thread in self._pumps:
            thread.start()

    def _unsubscribe(self) -> None:
        with self._lock:
            subs, self._subs = self._subs, None
        if subs is not None:
            subs.observations.undeclare()
            subs.profile.undeclare()
            subs.camera.undeclare()
            subs.chat.close()

    def _pump_chat(self, chat: ChatClient) -> None:
        while not self.stop.is_set() and self._subs is not None and self._subs.chat is chat:
            try:
                event = chat.events.get(timeout=0.5)
            except queue.Empty:
                continue
            self.app.post_message(ChatEvent(event))

    def _pump_obs(self, subscriber: zenoh.Subscriber) -> None:
        for sample in subscriber:
            try:
                obs = decode(sample.payload.to_bytes(), Observation, str(sample.encoding))
            except DecodeFailure:
                continue
            self.app.post_message(SceneUpdate(obs))

    def _pump_camera(self, subscriber: zenoh.Subscriber) -> None:
        for sample in subscriber:
            try:
                rgb = rgb_from_png(sample.payload.to_bytes())
            except ValueError:
                continue  # not a PNG: nothing to draw
            self.app.post_message(CameraFrame(rgb))

    def _pump_profile(self, subscriber: zenoh.Subscriber, user: str) -> None:
        for _sample in subscriber:
            self.app.post_message(ProfileChange(user))

    def switch(self, user: str | None = None, robot: str | None = None) -> None:
        """Listen as another user or to another robot (call from a worker thread)."""
        keys.assistant(user or self.user, "in")  # ValueError for a bad name, before anything
        keys.sim(robot or self.robot, "obs")
        self._unsubscribe()
        self.user, self.robot = user or self.user, robot or self.robot
        self._subscribe()

    # requests (call from worker threads) ---------------------------------------------------
    def _session(self) -> zenoh.Session:
        """The session, waiting (up to CONNECT_WAIT_S) while it is being opened; never
        longer than the app lives."""
        deadline = time.monotonic() + CONNECT_WAIT_S
        while not self.ready.wait(0.1):
            if self._thread is None or self.stop.is_set() or time.monotonic() > deadline:
                raise RequestFailed("bus", f"not connected to the router at {self.config.router}")
        assert self.session is not None
        return self.session

    def send(self, text: str) -> str:
        self._session()
        assert self._subs is not None
        return self._subs.chat.send(text)

    def profile(self) -> ProfileView:
        return ProfilesClient(self._session(), self.user).get()

    def remove(self, p: Preference) -> ApplyReply:
        op = Operation(op="remove", kind=p.kind, key=p.key, words=p.words)
        return ProfilesClient(self._session(), self.user).apply(
            f"(removed in the app) {p.words}", operations=[op]
        )

    def scene(self) -> Observation:
        return SimClient(self._session(), self.robot).state()

    def reset(self, seed: int, objects: int) -> Observation:
        sim = SimClient(self._session(), self.robot)
        try:
            return sim.reset(ResetRequest(seed=seed, objects=objects))
        except SceneRefused as refused:  # the app reports every failed request alike
            message = f"{sim.service} refused the scene: {refused}"
            raise RequestFailed(sim.service, message) from None

    def info(self, role: str) -> ServiceInfo | None:
        session = self._session()
        for service in list_alive(session):
            if service.role == role:
                try:
                    return request(
                        session,
                        keys.info(role, service.id),
                        Ping(seq=0),
                        ServiceInfo,
                        timeout_s=INFO_TIMEOUT_S,
                    )
                except RequestFailed:
                    return None
        return None
