"""The world as built: catalog breadth, regions and axes, a model with no welds."""

from __future__ import annotations

import mujoco

from sim_host.catalog import BLOCK_COLORS, BLOCK_SHAPES, BLOCK_SIZES, HOUSEHOLD, make_block
from sim_host.regions import REGION_POINTS, normalize_region, region_point
from sim_host.sim import Sim


def test_catalog_is_broad_enough() -> None:
    assert len(BLOCK_COLORS) >= 6 and len(BLOCK_SHAPES) >= 4 and len(BLOCK_SIZES) == 2
    assert len(HOUSEHOLD) >= 20
    categories = {spec.category for spec in HOUSEHOLD.values()}
    assert {"fruit", "toy", "dishes", "stationery"} <= categories
    assert all(spec.name and spec.category for spec in HOUSEHOLD.values())


def test_regions_follow_the_axes() -> None:
    # +x is right, +y is top (away from the viewer)
    x, y = region_point("top_left")
    assert x < 0 < y
    assert region_point("bottom_right")[0] > 0 > region_point("bottom_right")[1]
    assert region_point("center") == (0.0, 0.0)
    assert len(REGION_POINTS) == 9
    assert normalize_region("the top left corner") == "top_left"
    assert normalize_region("Centre") == "center"


def test_model_has_no_equality_constraints_and_free_objects() -> None:
    sim = Sim(
        [make_block(c, s, "small") for c, s in zip(BLOCK_COLORS, BLOCK_SHAPES * 2, strict=False)]
    )
    assert sim.model.neq == 0  # nothing is ever welded
    for body in sim.body_ids:
        joint = sim.model.body_jntadr[body]
        assert sim.model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_FREE
