"""`tabletalk up` with the app: the supervisor runs the stack on a thread (its log goes to a
file, since the app owns the terminal) and the Textual app runs in the foreground;
quitting the app stops every service."""

from __future__ import annotations

import threading
from pathlib import Path

import platformdirs

from bus.session import BusConfig
from tabletalk.services import ServiceSpec
from tabletalk.supervisor import Supervisor

APP_NAME = "tabletalk"


def log_path() -> Path:
    folder = Path(platformdirs.user_log_dir(APP_NAME))
    folder.mkdir(parents=True, exist_ok=True)
    return folder / "up.log"


def main(
    config: BusConfig, specs: tuple[ServiceSpec, ...], user: str, robot: str,
    auth: Path | None = None,
) -> int:  # fmt: skip
    from tui.app import TabletalkApp

    path = log_path()
    with path.open("a", encoding="utf-8") as log:
        supervisor = Supervisor(config, specs, out=log, auth=auth)
        thread = threading.Thread(target=supervisor.run, name="supervisor", daemon=True)
        thread.start()
        try:  # the app joins as its person (`up` gave them credentials)
            person = BusConfig.from_env(config.router, config.mode, person=user)
            app = TabletalkApp(person, user, robot, log_file=str(path))
            app.run()
        finally:
            supervisor.stop.set()
            thread.join(timeout=30)
    print(f"tabletalk: stopped; the services' log is {path}")
    return 0
