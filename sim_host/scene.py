"""Scenes: seeded random layouts and validated explicit ones, as a list of placements.

A placement says which object goes where on the table (or on / in which other placement).
Random layouts keep SAMPLE_GAP between footprints so fingers fit between objects; explicit
scenes are only required not to overlap. Every problem raises ValueError naming the object
(by its index in the scene list and its entity token) and the bad value.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bus.sim_messages import Scene, SceneObject
from sim_host import constants as C
from sim_host.catalog import (
    BLOCK_COLORS,
    BLOCK_SHAPES,
    BLOCK_SIZES,
    HOUSEHOLD_NAMES,
    RECEPTACLE_COLORS,
    RECEPTACLE_TYPES,
    ObjectSpec,
    make_block,
    make_household,
    make_receptacle,
)
from sim_host.geometry import Footprint, separation
from sim_host.regions import on_table

KINDS = ("block", "object", "receptacle")


@dataclass(frozen=True)
class Placement:
    spec: ObjectSpec
    x: float
    y: float
    yaw: float
    on: int | None = None  # index of the placement it starts on (or in, for a receptacle)

    def footprint(self) -> Footprint:
        h = self.spec.half_extents
        return Footprint(self.x, self.y, self.yaw, h[0], h[1])


def _label(index: int) -> str:
    return f"scene object {index} (<obj_{index + 1}>)"


def _fits_table(f: Footprint) -> bool:
    corners = [
        (f.x + sx * f.hx * math.cos(f.yaw) - sy * f.hy * math.sin(f.yaw),
         f.y + sx * f.hx * math.sin(f.yaw) + sy * f.hy * math.cos(f.yaw))
        for sx in (-1, 1)
        for sy in (-1, 1)
    ]  # fmt: skip
    return all(on_table(c) for c in corners)


def _sample_spot(
    rng: np.random.Generator, spec: ObjectSpec, placed: Sequence[Footprint], gap: float
) -> tuple[float, float, float]:
    lim_x, lim_y = C.TABLE_HALF_X - C.TABLE_EDGE_MARGIN, C.TABLE_HALF_Y - C.TABLE_EDGE_MARGIN
    for _ in range(C.SAMPLE_TRIES):
        x, y = rng.uniform(-lim_x, lim_x), rng.uniform(-lim_y, lim_y)
        if spec.kind == "receptacle":  # bins and trays stand square to the table edges
            yaw = float(rng.choice((0.0, math.pi / 2)))
        else:
            yaw = float(rng.uniform(-math.pi, math.pi))
        f = Footprint(float(x), float(y), yaw, spec.half_extents[0], spec.half_extents[1])
        if _fits_table(f) and all(separation(f, other) >= gap for other in placed):
            return f.x, f.y, f.yaw
    raise ValueError(
        f"could not fit {spec.name!r} on the table after {C.SAMPLE_TRIES} tries "
        f"({len(placed)} objects already placed); use fewer objects"
    )


def _check_count(total: int) -> None:
    if total > C.MAX_OBJECTS:
        raise ValueError(f"{total} objects requested; at most {C.MAX_OBJECTS} fit a scene")
    if total < 0:
        raise ValueError(f"object count must not be negative, got {total}")


def sample_specs(
    rng: np.random.Generator, n_objects: int, n_household: int = 0, n_receptacles: int = 0
) -> list[ObjectSpec]:
    """Random objects: receptacles first, then blocks with distinct colours while they last."""
    if not 0 <= n_household <= n_objects:
        raise ValueError(f"n_household must be in 0..n_objects ({n_objects}), got {n_household}")
    _check_count(n_objects + n_receptacles)
    specs = []
    for k in range(n_receptacles):
        kind = list(RECEPTACLE_TYPES)[int(rng.integers(len(RECEPTACLE_TYPES)))]
        specs.append(make_receptacle(kind, RECEPTACLE_COLORS[k % len(RECEPTACLE_COLORS)]))
    n_blocks = n_objects - n_household
    colors = list(rng.permutation(BLOCK_COLORS))
    while len(colors) < n_blocks:
        colors += list(rng.permutation(BLOCK_COLORS))
    used: set[tuple[str, str, str]] = set()
    for k in range(n_blocks):
        while True:
            shape = BLOCK_SHAPES[int(rng.integers(len(BLOCK_SHAPES)))]
            size = BLOCK_SIZES[int(rng.integers(len(BLOCK_SIZES)))]
            key = (str(colors[k]), shape, size)
            if key not in used:
                used.add(key)
                break
        specs.append(make_block(*key))
    names = rng.permutation(HOUSEHOLD_NAMES)[:n_household]
    specs += [make_household(str(name)) for name in names]
    return specs


def sample_scene(
    seed: int, n_objects: int, n_household: int = 0, n_receptacles: int = 0
) -> list[Placement]:
    """A seeded random scene with every object on the table, none overlapping."""
    rng = np.random.default_rng(seed)
    specs = sample_specs(rng, n_objects, n_household, n_receptacles)
    placed: list[Footprint] = []
    out = []
    for spec in specs:
        x, y, yaw = _sample_spot(rng, spec, placed, C.SAMPLE_GAP)
        out.append(Placement(spec, x, y, yaw))
        placed.append(out[-1].footprint())
    return out


# --- explicit scenes -----------------------------------------------------------------------


def _spec_of(index: int, obj: SceneObject, rng: np.random.Generator) -> ObjectSpec:
    label = _label(index)
    if obj.kind not in KINDS:
        raise ValueError(f"{label}: unknown kind {obj.kind!r} (known: {', '.join(KINDS)})")
    try:
        if obj.kind == "block":
            color = obj.color or str(rng.choice(BLOCK_COLORS))
            shape = obj.shape or str(rng.choice(BLOCK_SHAPES))
            size = obj.size or str(rng.choice(BLOCK_SIZES))
            return make_block(color, shape, size)
        if obj.kind == "object":
            return make_household(obj.name or str(rng.choice(HOUSEHOLD_NAMES)))
        shape = obj.shape or "bin"
        return make_receptacle(shape, obj.color or "gray")
    except ValueError as error:
        raise ValueError(f"{label}: {error}") from None


def _check_supports(objects: Sequence[SceneObject], specs: Sequence[ObjectSpec]) -> None:
    n = len(objects)
    for i, obj in enumerate(objects):
        if obj.on is None:
            continue
        if not 0 <= obj.on < n or obj.on == i:
            raise ValueError(
                f"{_label(i)}: 'on' must name another scene index in 0..{n - 1}, got {obj.on}"
            )
        if specs[i].kind == "receptacle":
            raise ValueError(f"{_label(i)}: a receptacle must stand on the table, not on {obj.on}")
    for i in range(n):  # no cycles
        seen, j = set(), i
        while objects[j].on is not None:
            if j in seen:
                raise ValueError(f"{_label(i)}: 'on' chain loops back on itself")
            seen.add(j)
            j = objects[j].on  # type: ignore[assignment]
    for i in range(n):
        for j in range(i + 1, n):
            on = objects[i].on
            if on is not None and on == objects[j].on and specs[on].kind != "receptacle":
                raise ValueError(
                    f"{_label(i)} and {_label(j)} are both on scene object {on}; "
                    "one thing per support"
                )


def _spot_on(
    index: int, obj: SceneObject, spec: ObjectSpec, base: Placement, siblings: Sequence[Footprint],
    rng: np.random.Generator,
) -> tuple[float, float]:  # fmt: skip
    """Where an object starting on (or in) ``base`` goes."""
    if base.spec.kind != "receptacle":
        if obj.position is not None:
            if not base.footprint().contains(obj.position):
                raise ValueError(
                    f"{_label(index)}: position {list(obj.position)} "
                    "is not over the object it is on"
                )
            return float(obj.position[0]), float(obj.position[1])
        return base.x, base.y
    ix, iy, _ = base.spec.interior  # type: ignore[misc]
    inner = Footprint(base.x, base.y, base.yaw, ix, iy)
    r = spec.footprint_radius
    if obj.position is not None:
        if not inner.contains(obj.position, margin=-r):
            raise ValueError(
                f"{_label(index)}: position {list(obj.position)} is not inside its receptacle"
            )
        return float(obj.position[0]), float(obj.position[1])
    for _ in range(C.SAMPLE_TRIES):
        local = rng.uniform(-1, 1, 2) * np.maximum([ix - r, iy - r], 0.0)
        ax, ay = inner.axes()
        point = np.array([base.x, base.y]) + local[0] * ax + local[1] * ay
        f = Footprint(float(point[0]), float(point[1]), obj.yaw, *spec.half_extents[:2])
        if all(separation(f, s) >= 0.005 for s in siblings):
            return f.x, f.y
    raise ValueError(f"{_label(index)}: no room left inside its receptacle")


def scene_placements(scene: Scene, seed: int = 0) -> list[Placement]:
    """Validate an explicit scene and resolve its blanks (sampled from ``seed``)."""
    rng = np.random.default_rng(seed)
    objects = scene.objects
    _check_count(len(objects))
    specs = [_spec_of(i, obj, rng) for i, obj in enumerate(objects)]
    _check_supports(objects, specs)
    for i, obj in enumerate(objects):
        if obj.position is not None and len(obj.position) != 2:
            raise ValueError(f"{_label(i)}: position must be [x, y], got {list(obj.position)}")
        if not math.isfinite(obj.yaw):
            raise ValueError(f"{_label(i)}: yaw must be finite, got {obj.yaw}")
    placements: list[Placement | None] = [None] * len(objects)
    # table-level objects first: given positions, then sampled ones
    on_table_ids = [i for i, o in enumerate(objects) if o.on is None]
    given = [i for i in on_table_ids if objects[i].position is not None]
    footprints: dict[int, Footprint] = {}
    for i in given:
        x, y = (float(v) for v in objects[i].position)  # type: ignore[union-attr]
        f = Footprint(x, y, objects[i].yaw, *specs[i].half_extents[:2])
        if not _fits_table(f):
            lim = (C.TABLE_HALF_X - C.TABLE_EDGE_MARGIN, C.TABLE_HALF_Y - C.TABLE_EDGE_MARGIN)
            raise ValueError(
                f"{_label(i)}: position {[x, y]} puts {specs[i].name!r} off the table "
                f"(footprint must stay within x in ±{lim[0]:.2f}, y in ±{lim[1]:.2f})"
            )
        for j, other in footprints.items():
            if separation(f, other) < 0.0:
                raise ValueError(
                    f"{_label(i)} at {[x, y]} overlaps {_label(j)} at {[other.x, other.y]}"
                )
        footprints[i] = f
        placements[i] = Placement(specs[i], x, y, objects[i].yaw)
    by_size = sorted(
        on_table_ids, key=lambda i: -specs[i].half_extents[0] * specs[i].half_extents[1]
    )
    for i in by_size:  # big things (bins, trays) first, while there is room for them
        if placements[i] is None:
            x, y, yaw = _sample_spot(rng, specs[i], list(footprints.values()), C.SAMPLE_GAP)
            footprints[i] = Footprint(x, y, yaw, *specs[i].half_extents[:2])
            placements[i] = Placement(specs[i], x, y, yaw)
    # then stacked / contained objects, supports before what they carry
    pending = [i for i, o in enumerate(objects) if o.on is not None]
    while pending:
        for i in list(pending):
            base_index = objects[i].on
            base = placements[base_index]  # type: ignore[index]
            if base is None:
                continue
            siblings = [
                placements[j].footprint()  # type: ignore[union-attr]
                for j, o in enumerate(objects)
                if o.on == base_index and placements[j] is not None
            ]
            x, y = _spot_on(i, objects[i], specs[i], base, siblings, rng)
            placements[i] = Placement(specs[i], x, y, objects[i].yaw, on=base_index)
            pending.remove(i)
    return [p for p in placements if p is not None]
