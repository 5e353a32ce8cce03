"""A camera frame in terminal cells: each cell is two pixels, the upper half block ▀ in the
top pixel's colour on the bottom pixel's colour. Works in any colour terminal, over SSH too."""

from __future__ import annotations

import numpy as np
from PIL import Image
from rich.text import Text

HALF_BLOCK = "▀"


def render_frame(rgb: np.ndarray, width: int, height: int) -> Text:
    """``rgb`` (H, W, 3) uint8 scaled to ``width`` x ``2 * height`` pixels."""
    small = np.asarray(Image.fromarray(rgb).resize((width, 2 * height), Image.BILINEAR))
    text = Text()
    for row in range(height):
        top, bottom = small[2 * row], small[2 * row + 1]
        for (r1, g1, b1), (r2, g2, b2) in zip(top, bottom, strict=True):
            text.append(HALF_BLOCK, f"#{r1:02x}{g1:02x}{b1:02x} on #{r2:02x}{g2:02x}{b2:02x}")
        if row < height - 1:
            text.append("\n")
    return text
