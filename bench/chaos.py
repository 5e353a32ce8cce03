"""`tabletalk bench chaos`: the whole stack under `tabletalk up --headless` (with its
credentials) while K people chat through the assistant, first calm (the baseline), then
with a random service killed with SIGKILL every few seconds.

Every turn ends one of three ways: ``completed`` (the assistant's reply came), ``failed_clear``
(a reply, or the client's own error, that names what went missing: a service not available
or restarted, the assistant gone during the turn) or a ``silent_hang`` (the turn timed out
with no word of why: must be 0). Each person states preferences with a unique marker; every
one the assistant acknowledged must be in their profile at the end (``preferences_lost``:
must be 0). ``max_recovery_s`` is the longest a kill took until every service was alive
again (target <= 10 s).
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import msgspec

from bench.harness import Progress, Row, median
from bus import credentials
from bus.chat import AssistantUnavailable, ChatClient
from bus.profiles_client import ProfilesClient
from bus.session import BusConfig, open_session
from tabletalk.doctor import check
from tabletalk.local_graph import free_endpoint
from tabletalk.services import expected_roles

VICTIMS = ("sim", "model", "profiles", "assistant", "router")
UP_TIMEOUT_S = 120.0
RECOVERY_TIMEOUT_S = 60.0
SETTLE_S = 15.0  # after the last kill, before the profiles are checked
CLEAR_WORDS = ("not available", "not answering", "restarted", "went away", "unavailable",
               "did not answer", "isn't running", "is not running", "did not take up")  # fmt: skip


@dataclass(frozen=True)
class ChaosConfig:
    minutes: float = 3.0  # of chaos, after the calm baseline
    users: int = 4
    kill_every_s: float = 10.0
    calm_s: float = 45.0  # the baseline: the same people, nothing killed
    turn_timeout_s: float = 120.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("minutes", "kill_every_s", "calm_s", "turn_timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"bad {name} {getattr(self, name)!r}: must be > 0")
        if self.users < 1:
            raise ValueError(f"bad users {self.users}: at least 1")


class Window(msgspec.Struct):
    """One phase's turns."""

    seconds: float
    turns: int
    completed: int
    failed_clear: int
    silent_hangs: int
    turns_per_min: float


class ChaosResult(msgspec.Struct):
    minutes: float
    users: int
    turns: int  # the chaos phase's
    completed: int
    failed_clear: int
    silent_hangs: int
    preferences_acknowledged: int
    preferences_lost: int
    kills: dict[str, int]
    max_recovery_s: float
    recovery_p50_s: float
    baseline: Window  # the calm phase, same people, same stack
    chaos: Window
    hangs: list[str]  # the first few silent hangs' messages, to look into


@dataclass
class _Tally:
    completed: int = 0
    failed_clear: int = 0
    silent: int = 0
    hangs: list[str] = field(default_factory=list)

    def window(self, seconds: float) -> Window:
        turns = self.completed + self.failed_clear + self.silent
        return Window(round(seconds, 1), turns, self.completed, self.failed_clear, self.silent,
                      round(60.0 * turns / seconds, 2))  # fmt: skip


class _Person(threading.Thread):
    """One person chatting in turns until told to stop: a preference with a unique marker,
    a question, an instruction, again and again."""

    def __init__(self, name: str, config: BusConfig, timeout_s: float, stop: threading.Event,
                 tallies: dict[str, _Tally], phase: list[str]) -> None:  # fmt: skip
        super().__init__(name=f"chaos-{name}", daemon=True)
        self.person, self.config, self.timeout_s = name, config, timeout_s
        self.stop, self.tallies, self.phase = stop, tallies, phase
        self.acknowledged: list[str] = []

    def _say(self, n: int) -> tuple[str, str | None]:
        marker = f"{self.person}-{n}"
        return [
            (f"I like my table tidy, remark {marker}", marker),
            ("what do you see?", None),
            ("put the red block in the top left corner", None),
        ][n % 3]

    def run(self) -> None:
        with open_session(self.config) as session, ChatClient(session, self.person) as chat:
            n = 0
            while not self.stop.is_set():
                text, marker = self._say(n)
                n += 1
                tally = self.tallies[self.phase[0]]
                try:
                    summary = chat.ask(text, self.timeout_s)
                except AssistantUnavailable as error:
                    said = str(error)
                    if any(w in said for w in CLEAR_WORDS) and "did not finish" not in said:
                        tally.failed_clear += 1
                    else:
                        tally.silent += 1
                        tally.hangs.append(f"{self.person}: {text!r}: {said}")
                    time.sleep(1.0)
                    continue
                if any(w in summary.reply for w in CLEAR_WORDS):
                    tally.failed_clear += 1
                    continue
                tally.completed += 1
                if marker and summary.intent == "preference":
                    self.acknowledged.append(marker)


def _up(endpoint: str, folder: Path, db: Path) -> subprocess.Popen[bytes]:
    env = {**os.environ, "TABLETALK_ROUTER": endpoint, credentials.AUTH_ENV: str(folder),
           "TABLETALK_PROFILES_DB": str(db), "PYTHONUNBUFFERED": "1"}  # fmt: skip
    env.pop("TABLETALK_PARENT_PID", None)
    return subprocess.Popen(
        [sys.executable, "-m", "tabletalk", "up", "--headless"], env=env,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip


def run(config: ChaosConfig, progress: Progress) -> ChaosResult:
    rng = random.Random(config.seed)
    endpoint = free_endpoint()
    with tempfile.TemporaryDirectory(prefix="tabletalk-chaos-") as scratch:
        folder, db = Path(scratch) / "auth", Path(scratch) / "profiles.db"
        deployment = credentials.ensure(folder, endpoint)
        people = [f"chaos{i + 1}" for i in range(config.users)]
        for name in people:
            deployment, _ = credentials.add_person(folder, name)
        admin = BusConfig(router=endpoint, user=credentials.ADMIN,
                          password=deployment.password(credentials.ADMIN))  # fmt: skip
        up = _up(endpoint, folder, db)
        try:
            return _chaos(config, rng, endpoint, deployment, people, admin, progress)
        finally:
            os.killpg(up.pid, signal.SIGINT)
            try:
                up.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(up.pid, signal.SIGKILL)
                up.wait()


def _chaos(config, rng, endpoint, deployment, people, admin, progress) -> ChaosResult:
    roles = set(expected_roles())
    progress(f"chaos: starting the stack on {endpoint}")
    if _recovery(admin, roles, time.monotonic(), UP_TIMEOUT_S) >= UP_TIMEOUT_S:
        raise RuntimeError(f"the stack did not come up within {UP_TIMEOUT_S:g} s")
    stop = threading.Event()
    tallies = {"calm": _Tally(), "chaos": _Tally()}
    phase = ["calm"]
    crowd = [
        _Person(name, BusConfig(router=endpoint, user=name, password=deployment.password(name)),
                config.turn_timeout_s, stop, tallies, phase)
        for name in people
    ]  # fmt: skip
    for person in crowd:
        person.start()
    progress(f"chaos: {config.users} people chatting, calm for {config.calm_s:g} s (baseline)")
    time.sleep(config.calm_s)
    phase[0] = "chaos"
    kills: dict[str, int] = dict.fromkeys(VICTIMS, 0)
    recoveries: list[float] = []
    ends = time.monotonic() + 60.0 * config.minutes
    while time.monotonic() < ends:
        time.sleep(config.kill_every_s)
        victim = rng.choice(VICTIMS)
        pid = _pid_of(admin, victim)
        if pid is None:
            continue
        os.kill(pid, signal.SIGKILL)
        kills[victim] += 1
        recoveries.append(_recovery(admin, roles, time.monotonic(), replaced=(victim, pid)))
        left = max(0.0, ends - time.monotonic())
        progress(f"chaos: killed {victim}, back in {recoveries[-1]:.1f} s ({left:.0f} s left)")
    stop.set()
    for person in crowd:
        person.join(config.turn_timeout_s + 10)
    time.sleep(SETTLE_S)
    acknowledged, lost = _check_preferences(admin, crowd)
    calm, chaos = tallies["calm"], tallies["chaos"]
    return ChaosResult(
        minutes=config.minutes, users=config.users,
        turns=chaos.completed + chaos.failed_clear + chaos.silent, completed=chaos.completed,
        failed_clear=chaos.failed_clear, silent_hangs=chaos.silent,
        preferences_acknowledged=acknowledged, preferences_lost=lost, kills=kills,
        max_recovery_s=round(max(recoveries, default=0.0), 2),
        recovery_p50_s=round(median(recoveries), 2) if recoveries else 0.0,
        baseline=calm.window(config.calm_s), chaos=chaos.window(60.0 * config.minutes),
        hangs=calm.hangs[:5] + chaos.hangs[:5],
    )  # fmt: skip


def _pid_of(admin: BusConfig, role: str) -> int | None:
    try:
        with open_session(admin) as session:
            report = check(session, admin, [role])
    except Exception:  # the router is down: the next kill waits for it
        return None
    return next((s.pid for s in report.services if s.role == role and s.pid), None)


def _recovery(
    admin: BusConfig,
    roles: set[str],
    since: float,
    limit_s: float = RECOVERY_TIMEOUT_S,
    replaced: tuple[str, int] | None = None,
) -> float:
    """Seconds from ``since`` (a kill, the start) until every role answers, the killed one
    (``replaced``: role, pid) from a new process (its old token may linger a moment). A
    fresh session each try: the router may not be up, and a killed one takes every
    session's routes with it."""
    while time.monotonic() - since < limit_s:
        try:
            with open_session(admin) as session:
                report = check(session, admin, sorted(roles))
        except Exception:
            report = None
        if report is not None and report.ok:
            pids = {s.role: s.pid for s in report.services if not s.error}
            if replaced is None or pids.get(replaced[0]) not in (None, replaced[1]):
                return time.monotonic() - since
        time.sleep(0.25)
    return limit_s


def _check_preferences(admin: BusConfig, crowd: list[_Person]) -> tuple[int, int]:
    """Every acknowledged marker must be in its person's profile (history included)."""
    acknowledged = lost = 0
    with open_session(admin) as session:
        for person in crowd:
            view = ProfilesClient(session, person.person).get(history=True)
            said = " ".join(p.words for p in view.preferences)
            acknowledged += len(person.acknowledged)
            lost += sum(marker not in said for marker in person.acknowledged)
    return acknowledged, lost


def rows(r: ChaosResult) -> list[Row | str]:
    b, c = r.baseline, r.chaos
    return [
        Row("turns per minute", c.turns_per_min, b.turns_per_min,
            c.turns_per_min / b.turns_per_min if b.turns_per_min else None),
        Row("completed", c.completed, b.completed),
        Row("failed, saying why", c.failed_clear, b.failed_clear),
        Row("silent hangs (must be 0)", c.silent_hangs, b.silent_hangs),
        Row("preferences lost (must be 0)", r.preferences_lost, note=f"of "
            f"{r.preferences_acknowledged} acknowledged"),
        Row("max recovery s (<= 10)", r.max_recovery_s, note=f"p50 {r.recovery_p50_s:.2f} s"),
        "kills: " + ", ".join(f"{k} {v}" for k, v in r.kills.items()),
        f"value: {r.minutes:g} min of chaos, {r.users} people; baseline: the calm "
        f"{b.seconds:g} s before it",
    ]  # fmt: skip
