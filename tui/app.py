"""`tabletalk tui`: chat with the robot, watch it work, see and edit what it knows about you.

Layout: the chat (replies as markdown, streamed as events arrive; the input keeps a
history) on the left; the live scene map, the plan and the profile on the right; a status
bar with the services' liveliness, the model version and the last latencies. The UI thread
never blocks: the bus lives in tui.bridge, slow calls run in thread workers, and results come
back as messages.
"""

from __future__ import annotations

import time

from rich.text import Text
from textual import on, work
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.widgets import Footer, Input, Markdown, Static

from bus.assistant_messages import DEFAULT_ROBOT
from bus.rpc import RequestFailed
from bus.session import BusConfig
from tui.bridge import (
    Bridge,
    CameraFrame,
    ChatEvent,
    Connected,
    ProfileChange,
    SceneUpdate,
    ServiceChange,
)
from tui.widgets import (
    HistoryInput,
    PlanPanel,
    PlanStep,
    PlanView,
    ProfileTable,
    ScenePanel,
    StatusBar,
)

HELP = """**Talk to the robot** in plain words: *put the red block on the blue one*,
*I like red things in the top left corner*, *put the red block where I like it*,
*what do you see?*, *why did you do that?*, *stop*.

| command | |
|---|---|
| `/user NAME` | talk as someone else (their profile) |
| `/robot ID` | talk to another robot |
| `/reset [SEED]` | a new random scene |
| `/forget` | erase what I know about you (asks first) |
| `/export` | everything stored about you, as JSON |
| `/help` · `/quit` | this · leave (also `q` on an empty line, or ctrl+q) |

`f2` switches the scene panel between the map and the camera.

In the profile panel (`f3`), `d` deletes the highlighted preference."""
DEFAULT_USER = "guest"
RESET_OBJECTS = 4


class TabletalkApp(App):
    CSS_PATH = "app.tcss"
    TITLE = "tabletalk"
    BINDINGS = [
        Binding("ctrl+q", "quit", "quit", priority=True),
        Binding("q", "quit", "quit", show=False),
        Binding("escape", "focus_chat", "leave input", show=False),
        Binding("f1", "help", "help"),
        Binding("ctrl+r", "reset", "new scene"),
        Binding("f3", "focus_profile", "profile"),
        Binding("f2", "camera", "map/camera"),
    ]

    def __init__(
        self,
        config: BusConfig,
        user: str = DEFAULT_USER,
        robot: str = DEFAULT_ROBOT,
        connect: bool = True,
        log_file: str = "",
    ) -> None:
        super().__init__()
        self.config = config
        self.user, self.robot = user, robot
        self.bridge = Bridge(self, config, user, robot)
        self.connect = connect
        self.log_file = log_file
        self.alive: dict[str, set[str]] = {}
        self.gone: set[str] = set()  # roles seen going away, not back yet
        self.outbox: list[str] = []  # said while no assistant was alive
        self.connected = False  # Connected handled: later services load their panels
        self.model_version = ""
        self.latency = ""
        self.plan = PlanView()
        self.turn_id = ""
        self.sent_at: dict[str, float] = {}
        self.first_step: dict[str, float] = {}

    def compose(self) -> ComposeResult:
        with Horizontal(id="body"):
            with Vertical(id="chat"):
                yield VerticalScroll(id="messages")
                yield HistoryInput(placeholder="say something… (/help)", id="say")
            with Vertical(id="side"):
                yield ScenePanel(id="scene")
                yield PlanPanel(id="plan")
                yield ProfileTable(id="profile")
        yield StatusBar(id="status")
        yield Footer()

    def on_mount(self) -> None:
        self.query_one("#scene", ScenePanel).border_title = "scene"
        self.query_one("#plan", PlanPanel).border_title = "plan"
        self.query_one("#profile", ProfileTable).border_title = f"profile · {self.user}"
        self.query_one("#scene", ScenePanel).show(None)
        self.query_one("#plan", PlanPanel).show(self.plan)
        self._status()
        where = f" (the services log to `{self.log_file}`)" if self.log_file else ""
        self.note(f"Connecting to the bus at {self.config.router} as **{self.user}**{where} …")
        if self.connect:
            self.bridge.start()
        self.query_one("#say", HistoryInput).focus()

    def on_unmount(self) -> None:
        self.bridge.close()

    # chat ---------------------------------------------------------------------------------
    def note(self, markdown: str, classes: str = "note") -> None:
        messages = self.query_one("#messages", VerticalScroll)
        messages.mount(Markdown(markdown, classes=classes))
        messages.scroll_end(animate=False)

    def say_user(self, text: str) -> None:
        messages = self.query_one("#messages", VerticalScroll)
        messages.mount(Static(Text(f"{self.user}: {text}", style="bold"), classes="you"))
        messages.scroll_end(animate=False)

    @on(Input.Submitted, "#say")
    def submitted(self, event: Input.Submitted) -> None:
        text = event.value.strip()
        box = self.query_one("#say", HistoryInput)
        box.value = ""
        if not text:
            return
        box.remember(text)
        if text.startswith("/"):
            self.command(text)
            return
        self.say_user(text)
        self.deliver(text)

    def deliver(self, text: str) -> None:
        """Send now, or hold until the assistant is alive (a message published while it is
        away would be lost). The assistant itself waits for the services a turn uses while
        the stack starts."""
        if self.alive.get("assistant"):
            self.send(text)
            return
        self.outbox.append(text)
        self.note(
            "*The assistant isn't running yet; your message goes as soon as it is.*", "status"
        )

    def flush_outbox(self) -> None:
        if self.outbox and self.alive.get("assistant"):
            for text in self.outbox:
                self.send(text)
            self.outbox.clear()

    @work(thread=True, group="send")
    def send(self, text: str) -> None:
        try:
            message_id = self.bridge.send(text)
        except RequestFailed as error:
            self.call_from_thread(self.note, f"**Not sent:** {error}", "error")
            return
        self.sent_at[message_id] = time.monotonic()

    def command(self, text: str) -> None:
        name, _, arg = text[1:].partition(" ")
        arg = arg.strip()
        if name in ("help", "h", "?"):
            self.note(HELP, "help")
        elif name == "user" and arg:
            self.switch(user=arg)
        elif name == "robot" and arg:
            self.switch(robot=arg)
        elif name == "reset":
            self.reset_scene(int(arg) if arg.isdigit() else int(time.time()) % 10_000)
        elif name == "forget":
            self.say_user("forget me")
            self.deliver("forget me")
        elif name == "export":
            self.say_user("export my profile")
            self.deliver("export my profile")
        elif name in ("quit", "q", "exit"):
            self.exit()
        else:
            self.note(f"Unknown command `{text}`: try `/help`.", "error")

    # bus messages (all on the UI thread) --------------------------------------------------
    def on_connected(self, message: Connected) -> None:
        self.note(f"Connected to {message.router}. Say **help** or `/help` to start.")
        self.connected = True
        if self.alive.get("profiles"):  # else when it comes up (a stack that is starting)
            self.refresh_profile()
        if self.alive.get("sim"):
            self.refresh_scene()

    def on_service_change(self, message: ServiceChange) -> None:
        role, was = message.service.role, bool(self.alive.get(message.service.role))
        ids = self.alive.setdefault(role, set())
        (ids.add if message.alive else ids.discard)(message.service.id)
        now = bool(ids)
        if was and not now:
            self.gone.add(role)
            self.note(f"⚠ The **{role}** service went away; I'll say when it is back.", "error")
        elif now and role in self.gone:
            self.gone.discard(role)
            self.note(f"The **{role}** service is back.")
        if role == "model" and now:
            self.fetch_model_version()
        if now and not was and self.connected:  # before that, on_connected loads them
            if role == "profiles":
                self.refresh_profile()
            elif role == "sim":
                self.refresh_scene()
        if now:
            self.flush_outbox()
        self._status()

    def on_scene_update(self, message: SceneUpdate) -> None:
        self.query_one("#scene", ScenePanel).show(message.observation)

    def on_camera_frame(self, message: CameraFrame) -> None:
        self.query_one("#scene", ScenePanel).show_frame(message.rgb)

    def on_profile_change(self, message: ProfileChange) -> None:
        if message.user == self.user:
            self.refresh_profile()

    def on_chat_event(self, message: ChatEvent) -> None:
        e = message.event
        if e.message_id and e.message_id != self.turn_id and e.kind != "done":
            self.turn_id = e.message_id
            self.plan = PlanView()
        kind = e.kind
        if kind == "reply":
            self.note(e.text, "reply")
        elif kind == "instruction":
            self.plan.instruction, self.plan.pending = e.text, list(e.pending)
        elif kind == "step_started":
            self.first_step.setdefault(e.message_id, time.monotonic())
            self.plan.steps.append(PlanStep(e.step))
            self.plan.status = ""  # a status (waiting, re-planning) holds until work goes on
        elif kind == "step_finished":
            for s in reversed(self.plan.steps):
                if s.step == e.step and s.state == "running":
                    s.state, s.reason = ("done" if e.ok else "failed"), e.reason
                    break
        elif kind == "scene" and e.observation is not None:
            self.query_one("#scene", ScenePanel).show(e.observation)
        elif kind == "explanation":
            self.plan.explanation = e.text
        elif kind == "status":
            self.plan.status = e.text
            self.note(f"*{e.text}*", "status")
        elif kind == "error":
            self.note(f"**Error:** {e.text}", "error")
        elif kind == "done" and e.summary is not None:
            self.plan.pending = []  # a turn that stopped early will not run the rest
            self._latencies(e.message_id, e.summary.elapsed_s)
        self.query_one("#plan", PlanPanel).show(self.plan)

    def _latencies(self, message_id: str, elapsed_s: float) -> None:
        sent = self.sent_at.pop(message_id, None)
        first = self.first_step.pop(message_id, None)
        parts = []
        if sent is not None and first is not None:
            parts.append(f"first step {1000 * (first - sent):.0f} ms")
        parts.append(f"turn {elapsed_s:.2f} s")
        self.latency = " · ".join(parts)
        self._status()

    def _status(self) -> None:
        alive = {role: bool(ids) for role, ids in self.alive.items()}
        self.query_one("#status", StatusBar).show(
            alive, self.model_version, self.latency, self.user, self.robot
        )

    # workers ------------------------------------------------------------------------------
    @work(thread=True, exclusive=True, group="profile")
    def refresh_profile(self) -> None:
        try:
            view = self.bridge.profile()
        except RequestFailed as error:
            self.call_from_thread(self.note, f"Profile unavailable: {error}", "error")
            return
        self.call_from_thread(self.query_one("#profile", ProfileTable).show, view.preferences)

    @work(thread=True, exclusive=True, group="scene")
    def refresh_scene(self) -> None:
        try:
            obs = self.bridge.scene()
        except RequestFailed as error:
            self.call_from_thread(self.note, f"No scene: {error}", "error")
            return
        self.call_from_thread(self.query_one("#scene", ScenePanel).show, obs)

    @work(thread=True, exclusive=True, group="scene")
    def reset_scene(self, seed: int) -> None:
        try:
            obs = self.bridge.reset(seed, RESET_OBJECTS)
        except RequestFailed as error:
            self.call_from_thread(self.note, f"Reset failed: {error}", "error")
            return
        self.call_from_thread(self.query_one("#scene", ScenePanel).show, obs)
        self.call_from_thread(self.note, f"New scene (seed {seed}).")

    @work(thread=True, group="info")
    def fetch_model_version(self) -> None:
        try:
            info = self.bridge.info("model")
        except RequestFailed:
            return  # not connected yet: the version comes with the next liveliness change
        if info is not None:
            self.model_version = info.details.get("checkpoint_sha256", info.version)
            self.call_from_thread(self._status)

    @work(thread=True, exclusive=True, group="switch")
    def switch(self, user: str | None = None, robot: str | None = None) -> None:
        try:
            self.bridge.switch(user=user, robot=robot)
        except (ValueError, RequestFailed) as error:
            self.call_from_thread(self.note, f"Cannot switch: {error}", "error")
            return
        self.user, self.robot = self.bridge.user, self.bridge.robot
        self.call_from_thread(self._switched)

    def _switched(self) -> None:
        self.query_one("#profile", ProfileTable).border_title = f"profile · {self.user}"
        self.note(f"Now talking as **{self.user}** to robot **{self.robot}**.")
        self._status()
        self.refresh_profile()
        self.refresh_scene()

    @on(ProfileTable.Remove)
    def remove_preference(self, message: ProfileTable.Remove) -> None:
        self._remove(message.preference)

    @work(thread=True, group="profile-write")
    def _remove(self, preference) -> None:
        try:
            self.bridge.remove(preference)
        except RequestFailed as error:
            self.call_from_thread(self.note, f"Could not delete: {error}", "error")
            return
        self.call_from_thread(self.note, f"Deleted: *{preference.words}*")
        self.refresh_profile()

    # actions ------------------------------------------------------------------------------
    def action_focus_chat(self) -> None:
        self.query_one("#messages", VerticalScroll).focus()

    def action_focus_profile(self) -> None:
        self.query_one("#profile", ProfileTable).focus()

    def action_camera(self) -> None:
        self.query_one("#scene", ScenePanel).toggle()

    def action_help(self) -> None:
        self.note(HELP, "help")

    def action_reset(self) -> None:
        self.reset_scene(int(time.time()) % 10_000)


def main(config: BusConfig, user: str, robot: str) -> int:
    TabletalkApp(config, user, robot).run()
    return 0
