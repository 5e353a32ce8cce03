"""Offscreen camera: RGB of the asked size with real content, and an object-id segmentation."""

from __future__ import annotations

import numpy as np
import pytest


def test_render_rgb_and_segmentation(env) -> None:
    env.reset(seed=2, n_objects=4)
    try:
        rgb, seg = env.render(160, 120, "top")
    except Exception as error:  # no OpenGL backend on this machine
        pytest.skip(f"offscreen rendering unavailable: {error}")
    assert rgb.shape == (120, 160, 3) and rgb.dtype == np.uint8
    assert seg.shape == (120, 160)
    assert rgb.reshape(-1, 3).std(axis=0).max() > 5  # not one flat colour
    ids = set(np.unique(seg).tolist())
    assert {1, 2, 3, 4} <= ids  # every object is visible from above
    # the pixels of an object carry its colour
    red = [o.id for o in env.observe().objects if o.color == "red"]
    for obj in red:
        pixels = rgb[seg == obj].astype(int)
        assert (pixels[:, 0] > pixels[:, 2]).mean() > 0.5
    front, _ = env.render(64, 48, "front")
    assert front.shape == (48, 64, 3)
    with pytest.raises(ValueError, match="unknown camera"):
        env.render(64, 48, "side")
