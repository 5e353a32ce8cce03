"""A training run's progress lines: stamped with the seconds since the start, on stderr and
in the run's log file. The heads trained on the encoder's states (agents.understanding,
profiles.extraction_train) report through this one logger."""

from __future__ import annotations

import sys
import time
from pathlib import Path


class Log:
    """Progress lines on stderr and in the run's log file."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._file = path.open("w", encoding="utf-8")
        self.start = time.perf_counter()

    def __call__(self, line: str) -> None:
        stamped = f"[{time.perf_counter() - self.start:7.1f}s] {line}"
        print(stamped, file=sys.stderr, flush=True)
        self._file.write(stamped + "\n")
        self._file.flush()
