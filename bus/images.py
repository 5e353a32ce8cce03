"""Camera frames as PNG bytes: how frames travel on the bus and sit in the training data.

In bus/ because both ends use it: the sim encodes, the runner, the model's training and the
TUI decode.
"""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

PNG_COMPRESS_LEVEL = 1  # fast to encode at the camera rate; frames are small anyway


def to_png(pixels: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format="PNG", compress_level=PNG_COMPRESS_LEVEL)
    return buffer.getvalue()


def rgb_from_png(data: bytes) -> np.ndarray:
    """(H, W, 3) uint8; ValueError for bytes that are not an image."""
    try:
        return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))
    except OSError as error:
        raise ValueError(f"not a PNG frame: {error}") from None
