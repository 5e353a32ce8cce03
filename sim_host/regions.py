"""Named table regions: points for corners, edge midpoints and centre; the usable table area.

Axes as in :mod:`sim_host.constants`: +x right, +y top (away from the viewer), origin at the
table centre.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from sim_host.constants import REGION_INSET, TABLE_EDGE_MARGIN, TABLE_HALF_X, TABLE_HALF_Y

_X = TABLE_HALF_X - REGION_INSET
_Y = TABLE_HALF_Y - REGION_INSET

REGION_POINTS: dict[str, tuple[float, float]] = {
    "top_left": (-_X, _Y),
    "top_right": (_X, _Y),
    "bottom_left": (-_X, -_Y),
    "bottom_right": (_X, -_Y),
    "top": (0.0, _Y),
    "bottom": (0.0, -_Y),
    "left": (-_X, 0.0),
    "right": (_X, 0.0),
    "center": (0.0, 0.0),
}

_ALIASES = {"centre": "center", "middle": "center"}
_FILLER = re.compile(r"\b(the|corner|side|edge|of|table|half|region)\b")


def normalize_region(text: str) -> str:
    """Map 'the top left corner', 'top-left', 'Top_Left' to 'top_left'; ValueError if unknown."""
    words = _FILLER.sub(" ", text.lower().replace("-", " ").replace("_", " ")).split()
    name = "_".join(_ALIASES.get(word, word) for word in words)
    if name not in REGION_POINTS:
        known = ", ".join(REGION_POINTS)
        raise ValueError(f"unknown region {text!r} (known: {known})")
    return name


def region_point(name: str) -> tuple[float, float]:
    return REGION_POINTS[normalize_region(name)]


def on_table(xy: Sequence[float], radius: float = 0.0) -> bool:
    """Whether a footprint of ``radius`` at ``xy`` lies inside the usable table area."""
    return (
        abs(xy[0]) <= TABLE_HALF_X - TABLE_EDGE_MARGIN - radius
        and abs(xy[1]) <= TABLE_HALF_Y - TABLE_EDGE_MARGIN - radius
    )
