"""Camera frames as PNG bytes: how frames travel on the bus and sit in the training data."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image


def to_png(pixels: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format="PNG", compress_level=1)
    return buffer.getvalue()


def rgb_from_png(data: bytes) -> np.ndarray:
    """(H, W, 3) uint8; ValueError for bytes that are not an image."""
    try:
        return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))
    except OSError as error:
        raise ValueError(f"not a PNG frame: {error}") from None
