"""The app's panels. Each one is given data by the app (on the UI thread) and draws it."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from rich.text import Text
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.message import Message
from textual.widgets import DataTable, Input, Static

from bus.profile_messages import Preference
from bus.sim_messages import Observation
from tui.camera_view import render_frame
from tui.scene_map import legend, render_map

MAP_WIDTH = 36
MAP_HEIGHT = 7
WORDS_WIDTH = 20  # the profile table's 'said' column


class HistoryInput(Input):
    """The chat input: up/down walk through what was sent before."""

    BINDINGS = [
        Binding("up", "older", "previous", show=False),
        Binding("down", "newer", "next", show=False),
    ]

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.history: list[str] = []
        self.cursor = 0

    async def _on_key(self, event) -> None:
        if event.character == "q" and not self.value:  # q on an empty line quits
            event.stop()
            event.prevent_default()
            self.app.exit()
            return
        await super()._on_key(event)

    def remember(self, text: str) -> None:
        if text and (not self.history or self.history[-1] != text):
            self.history.append(text)
        self.cursor = len(self.history)

    def action_older(self) -> None:
        if self.history and self.cursor > 0:
            self.cursor -= 1
            self.value = self.history[self.cursor]
            self.cursor_position = len(self.value)

    def action_newer(self) -> None:
        if self.cursor < len(self.history) - 1:
            self.cursor += 1
            self.value = self.history[self.cursor]
        else:
            self.cursor = len(self.history)
            self.value = ""
        self.cursor_position = len(self.value)


class ScenePanel(Static):
    """The live top-down map and what is on the table, or (f2) the latest camera frame."""

    def on_mount(self) -> None:
        self.camera = False
        self.obs: Observation | None = None
        self.frame = None

    def toggle(self) -> None:
        self.camera = not self.camera
        self.border_title = "camera" if self.camera else "scene"
        self.show(self.obs)

    def show_frame(self, rgb) -> None:
        self.frame = rgb
        if self.camera:
            self.show(self.obs)

    def show(self, obs: Observation | None) -> None:
        self.obs = obs
        if obs is not None:
            self.border_subtitle = f"{obs.robot} · step {obs.step}"
        if self.camera:
            self.update(
                render_frame(self.frame, MAP_WIDTH, MAP_HEIGHT)
                if self.frame is not None
                else Text("no camera frame yet", "dim")
            )
            return
        text = render_map(obs, MAP_WIDTH, MAP_HEIGHT)
        text.append("\n")
        text.append_text(legend(obs))
        self.update(text)


@dataclass
class PlanStep:
    step: str
    state: str = "running"  # running | done | failed
    reason: str = ""


@dataclass
class PlanView:
    instruction: str = ""
    steps: list[PlanStep] = field(default_factory=list)
    pending: list[str] = field(default_factory=list)  # the turn's later instructions
    explanation: str = ""
    status: str = ""


ICONS = {"running": ("▶", "bold yellow"), "done": ("✓", "green"), "failed": ("✗", "bold red")}
PENDING_ICON = "○"


class PlanPanel(VerticalScroll):
    """The instruction the model plans, its steps (done / failed / running) and why, then
    the turn's instructions still pending; it keeps the latest line in view."""

    def compose(self):
        yield Static(id="plan-text")

    def show(self, plan: PlanView) -> None:
        text = Text()
        if not plan.instruction and not plan.steps:
            text.append("no plan yet", "dim")
        if plan.instruction:
            text.append(plan.instruction + "\n", "bold")
        why = plan.explanation.partition(" because ")[2] or plan.explanation
        if why:
            text.append(f"why: {why}\n", "dim")
        for s in plan.steps:
            icon, style = ICONS[s.state]
            text.append(f"{icon} ", style)
            text.append(s.step)
            if s.reason:
                text.append(f" — {s.reason}", "red" if s.state == "failed" else "dim")
            text.append("\n")
        for step in plan.pending:
            text.append(f"{PENDING_ICON} {step}\n", "dim")
        if plan.status:
            text.append(plan.status, "italic yellow")
        text.rstrip()
        self.query_one("#plan-text", Static).update(text)
        self.scroll_end(animate=False)


class ProfileTable(DataTable):
    """Active preferences; ``d`` (or delete) removes the highlighted one."""

    BINDINGS = [Binding("d,delete", "remove", "delete preference")]

    class Remove(Message):
        def __init__(self, preference: Preference) -> None:
            super().__init__()
            self.preference = preference

    def on_mount(self) -> None:
        self.cursor_type = "row"
        self.add_column("said", width=WORDS_WIDTH)
        self.add_column("source")
        self.add_column("when")
        self.preferences: list[Preference] = []

    def show(self, preferences: list[Preference]) -> None:
        self.preferences = [p for p in preferences if p.valid_to is None]
        self.clear()
        for p in self.preferences:
            when = time.strftime("%d %b", time.localtime(p.said_at or p.valid_from)).lstrip("0")
            words = p.words if len(p.words) <= WORDS_WIDTH else p.words[: WORDS_WIDTH - 1] + "…"
            self.add_row(words, p.source, when, key=str(p.id))

    def action_remove(self) -> None:
        if self.preferences and 0 <= self.cursor_row < len(self.preferences):
            self.post_message(self.Remove(self.preferences[self.cursor_row]))


class StatusBar(Static):
    """Which services are alive, the model version, the last latencies, who and which robot."""

    def show(self, alive: dict[str, bool], model: str, latency: str, user: str, robot: str) -> None:
        text = Text()
        for role in ("router", "sim", "model", "profiles", "assistant"):
            up = alive.get(role, False)
            text.append("● " if up else "○ ", "green" if up else "red")
            text.append(role + " ", "" if up else "dim")
        text.append(f"│ model {model or '?'} │ {latency or 'no turns yet'} │ {user}@{robot}")
        self.update(text)
