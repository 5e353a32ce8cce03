"""What every bench shares: a figure beside its same-run baseline, the one percentile
definition, the one table printer and the one JSON printer.

A bench module is ``run(config, progress) -> Result`` (a msgspec Struct, printed as JSON with
the same keys run after run) and ``rows(result) -> list[Row | str]`` (its table).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TypeVar

import msgspec

Progress = Callable[[str], None]
Config = TypeVar("Config")
Result = TypeVar("Result", bound=msgspec.Struct)

LABEL_MIN_WIDTH = 28
NUMBER_WIDTH = 12
RATIO_WIDTH = 7
SMALL_RATIO = 0.1  # ratios below this keep two significant digits instead of two decimals


class Figure(msgspec.Struct):
    """One measured value beside its same-run baseline; ``ratio`` is value / baseline."""

    value: float
    baseline: float
    ratio: float

    @classmethod
    def beside(cls, value: float, baseline: float) -> Figure:
        return cls(value, baseline, ratio(value, baseline))


def ratio(value: float, baseline: float) -> float:
    """value / baseline; a zero baseline (nothing measured) is an error naming both."""
    if baseline == 0:
        raise ValueError(f"baseline is 0 (value {value}): nothing to compare against")
    return value / baseline


def _percentile(ordered: Sequence[float], q: float) -> float:
    """The ``q`` quantile (0 <= q <= 1) of sorted samples, interpolated linearly between the
    two closest ranks (numpy's default ``linear`` method, Hyndman & Fan type 7): the 0.5
    quantile of an even count is the mean of the middle two, so p50 is the median."""
    if not 0.0 <= q <= 1.0:
        raise ValueError(f"bad quantile {q}: must be within [0, 1]")
    if not ordered:
        raise ValueError("no samples to take a percentile of")
    position = q * (len(ordered) - 1)
    low = math.floor(position)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


def percentiles(samples: Iterable[float], *quantiles: float) -> tuple[float, ...]:
    """Several quantiles of ``samples``, sorted once: ``p50, p99 = percentiles(x, 0.5, 0.99)``."""
    ordered = sorted(samples)
    return tuple(_percentile(ordered, q) for q in quantiles)


def median(samples: Iterable[float]) -> float:
    return percentiles(samples, 0.5)[0]


@dataclass(frozen=True)
class Row:
    """One table line: a figure, its baseline and their ratio where it has one."""

    label: str
    value: float | int | str
    baseline: float | int | str | None = None
    ratio: float | None = None
    note: str = ""
    digits: int = 2  # decimals of value and baseline


def _cell(x: float | int | str | None, digits: int) -> str:
    if x is None:
        return ""
    if isinstance(x, str):
        return x
    if isinstance(x, int):
        return f"{x:,}"
    return f"{x:,.{digits}f}"


def _ratio_cell(x: float) -> str:
    """Two decimals, or two significant digits below SMALL_RATIO (0.008, not 0.01)."""
    return f"{x:.2f}" if abs(x) >= SMALL_RATIO else f"{x:.2g}"


def format_table(
    lines: Sequence[Row | str], value: str = "value", baseline: str = "baseline"
) -> str:
    """The figures as aligned columns (label, value, baseline, ratio, note); a plain string
    in ``lines`` is printed as it is (a note under the table)."""
    rows = [r for r in lines if isinstance(r, Row)]
    width = max([LABEL_MIN_WIDTH, *(len(r.label) for r in rows)])
    out = [f"{'figure':<{width}} {value:>{NUMBER_WIDTH}} {baseline:>{NUMBER_WIDTH}} {'ratio':>7}"]
    for r in lines:
        if isinstance(r, str):
            out.append(r)
            continue
        ratio_cell = "" if r.ratio is None else _ratio_cell(r.ratio)
        line = (
            f"{r.label:<{width}} {_cell(r.value, r.digits):>{NUMBER_WIDTH}} "
            f"{_cell(r.baseline, r.digits):>{NUMBER_WIDTH}} {ratio_cell:>{RATIO_WIDTH}}"
        )
        out.append(f"{line}  {r.note}".rstrip())
    return "\n".join(out)


def format_json(result: msgspec.Struct) -> str:
    return msgspec.json.encode(result).decode()


def progress(line: str) -> None:
    """Progress goes to stderr, so stdout holds only the table or the JSON."""
    print(line, file=sys.stderr, flush=True)


def main(
    run: Callable[[Config, Progress], Result],
    rows: Callable[[Result], Sequence[Row | str]],
    config: Config,
    as_json: bool,
    headers: tuple[str, str] = ("value", "baseline"),
) -> int:
    """Run one bench and print its result: JSON (``as_json``) or the table."""
    result = run(config, progress)
    print(format_json(result) if as_json else format_table(rows(result), *headers))
    return 0
