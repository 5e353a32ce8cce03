"""What can be on the table: blocks, household objects and receptacles, as primitive geoms.

Each entry is an :class:`ObjectSpec`, a plain description (geoms in the body frame, the body
origin at the centre of the object's bounding box, grasp axes) that :mod:`sim_host.world`
turns into MJCF. Nothing here knows MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sim_host.constants import (
    BLOCK_DENSITY,
    GRASP_CLEARANCE,
    MAX_FINGER_OPENING,
    OBJECT_DENSITY,
    RECEPTACLE_DENSITY,
)

Vec3 = tuple[float, float, float]
RGBA = tuple[float, float, float, float]

COLORS: dict[str, RGBA] = {
    "red": (0.85, 0.12, 0.12, 1.0),
    "green": (0.15, 0.65, 0.2, 1.0),
    "blue": (0.15, 0.3, 0.85, 1.0),
    "yellow": (0.95, 0.85, 0.1, 1.0),
    "white": (0.95, 0.95, 0.95, 1.0),
    "black": (0.08, 0.08, 0.08, 1.0),
    "purple": (0.55, 0.2, 0.7, 1.0),
    "orange": (0.98, 0.5, 0.08, 1.0),
    # only used by household objects and receptacles
    "pink": (0.95, 0.55, 0.7, 1.0),
    "brown": (0.5, 0.3, 0.15, 1.0),
    "gray": (0.55, 0.55, 0.58, 1.0),
}
BLOCK_COLORS = ("red", "green", "blue", "yellow", "white", "black", "purple", "orange")
BLOCK_SHAPES = ("cube", "cylinder", "triangle", "bar")
BLOCK_SIZES = ("small", "large")
BLOCK_HALF = {"small": 0.02, "large": 0.0275}  # half edge of a cube; other shapes scale from it
MAX_GRASP_WIDTH = 2 * MAX_FINGER_OPENING - 2 * GRASP_CLEARANCE
TRIANGLE_RADIUS_SCALE = 1.3  # circumradius of a triangle block / cube half edge
BAR_LENGTH_SCALE = 2.0  # bar half length / cube half edge
BAR_WIDTH_SCALE = 0.75  # bar half width / cube half edge


@dataclass(frozen=True)
class GeomSpec:
    """One primitive in the body frame. ``fromto`` (6 numbers) replaces ``pos`` for capsules
    and cylinders lying down; ``mesh`` names a mesh in the owning spec's ``meshes``."""

    type: str
    size: tuple[float, ...]
    pos: Vec3 = (0.0, 0.0, 0.0)
    fromto: tuple[float, ...] | None = None
    mesh: str | None = None
    color: str | None = None  # None: the object's colour


@dataclass(frozen=True)
class GraspAxis:
    """A way to hold the object: squeeze along ``angle`` (object frame) through ``offset``."""

    angle: float
    offset: tuple[float, float]
    width: float


@dataclass(frozen=True)
class ObjectSpec:
    kind: str  # "block" | "object" | "receptacle"
    name: str
    color: str
    shape: str
    category: str
    size: str
    geoms: tuple[GeomSpec, ...]
    half_extents: Vec3  # bounding box half size, body frame, centred on the body origin
    grasp_axes: tuple[GraspAxis, ...]
    density: float
    round: bool = False  # gets rolling friction so it comes to rest
    meshes: dict[str, tuple[float, ...]] = field(default_factory=dict)
    interior: tuple[float, float, float] | None = None  # receptacle: inner hx, hy, floor top z
    grasp_z: float = 0.0  # body-frame height to squeeze at: the widest part, not a waist

    @property
    def footprint_radius(self) -> float:
        return math.hypot(self.half_extents[0], self.half_extents[1])


# --- blocks ---------------------------------------------------------------------------------


def _box_axes(hx: float, hy: float) -> tuple[GraspAxis, ...]:
    axes = [GraspAxis(0.0, (0.0, 0.0), 2 * hx), GraspAxis(math.pi / 2, (0.0, 0.0), 2 * hy)]
    return tuple(axis for axis in axes if axis.width <= MAX_GRASP_WIDTH)


def _round_axes(radius: float, count: int = 4) -> tuple[GraspAxis, ...]:
    if 2 * radius > MAX_GRASP_WIDTH:
        return ()
    return tuple(GraspAxis(k * math.pi / count, (0.0, 0.0), 2 * radius) for k in range(count))


def triangle_vertices(radius: float, half_height: float) -> tuple[float, ...]:
    """An equilateral prism with one vertex toward +y, recentred on its bounding box."""
    shift = radius / 4  # the bounding box centre lies R/4 above the centroid
    points: list[float] = []
    for z in (-half_height, half_height):
        for angle in (90.0, 210.0, 330.0):
            a = math.radians(angle)
            points += [radius * math.cos(a), radius * math.sin(a) - shift, z]
    return tuple(round(p, 6) for p in points)


def _triangle_axes(radius: float) -> tuple[GraspAxis, ...]:
    """Squeeze along each altitude: one finger on a face, the other on the opposite edge."""
    centroid = (0.0, -radius / 4)
    axes = []
    for angle in (90.0, 210.0, 330.0):
        a = math.radians(angle)
        centre = (
            centroid[0] + 0.25 * radius * math.cos(a),
            centroid[1] + 0.25 * radius * math.sin(a),
        )
        axes.append(GraspAxis(a, (round(centre[0], 6), round(centre[1], 6)), 1.5 * radius))
    return tuple(axes)


def make_block(color: str, shape: str, size: str) -> ObjectSpec:
    """A toy block; ValueError names an unknown colour, shape or size."""
    if color not in BLOCK_COLORS:
        raise ValueError(f"unknown block colour {color!r} (known: {', '.join(BLOCK_COLORS)})")
    if shape not in BLOCK_SHAPES:
        raise ValueError(f"unknown block shape {shape!r} (known: {', '.join(BLOCK_SHAPES)})")
    if size not in BLOCK_SIZES:
        raise ValueError(f"unknown block size {size!r} (known: {', '.join(BLOCK_SIZES)})")
    h = BLOCK_HALF[size]
    meshes: dict[str, tuple[float, ...]] = {}
    if shape == "cube":
        geoms = (GeomSpec("box", (h, h, h)),)
        half = (h, h, h)
        axes = _box_axes(h, h)
    elif shape == "cylinder":
        geoms = (GeomSpec("cylinder", (h, h)),)
        half = (h, h, h)
        axes = _round_axes(h)
    elif shape == "triangle":
        r = TRIANGLE_RADIUS_SCALE * h
        mesh = f"triangle_{size}"
        meshes[mesh] = triangle_vertices(r, h)
        geoms = (GeomSpec("mesh", (), mesh=mesh),)
        half = (r * math.cos(math.radians(30)), 0.75 * r, h)
        axes = _triangle_axes(r)
    else:  # bar
        hx, hy = BAR_LENGTH_SCALE * h, BAR_WIDTH_SCALE * h
        geoms = (GeomSpec("box", (hx, hy, h)),)
        half = (hx, hy, h)
        axes = _box_axes(hx, hy)
    return ObjectSpec(
        kind="block",
        name=f"{size} {color} {shape}",
        color=color,
        shape=shape,
        category="block",
        size=size,
        geoms=geoms,
        half_extents=half,
        grasp_axes=axes,
        density=BLOCK_DENSITY,
        meshes=meshes,
    )


# --- household objects ----------------------------------------------------------------------


def _geom_bounds(geom: GeomSpec, meshes: dict[str, tuple[float, ...]]) -> tuple[Vec3, Vec3]:
    """Axis-aligned bounds of one primitive (conservative for lying cylinders/capsules)."""
    if geom.fromto is not None:
        r = geom.size[0]
        a, b = geom.fromto[:3], geom.fromto[3:]
        lo = tuple(min(a[i], b[i]) - r for i in range(3))
        hi = tuple(max(a[i], b[i]) + r for i in range(3))
        return lo, hi  # type: ignore[return-value]
    if geom.type == "mesh":
        v = meshes[geom.mesh or ""]
        xs, ys, zs = v[0::3], v[1::3], v[2::3]
        return (min(xs), min(ys), min(zs)), (max(xs), max(ys), max(zs))
    s = geom.size
    if geom.type == "box" or geom.type == "ellipsoid":
        ext = (s[0], s[1], s[2])
    elif geom.type == "sphere":
        ext = (s[0], s[0], s[0])
    elif geom.type == "cylinder":
        ext = (s[0], s[0], s[1])
    elif geom.type == "capsule":
        ext = (s[0], s[0], s[1] + s[0])
    else:
        raise ValueError(f"unsupported geom type {geom.type!r}")
    p = geom.pos
    return (p[0] - ext[0], p[1] - ext[1], p[2] - ext[2]), (
        p[0] + ext[0],
        p[1] + ext[1],
        p[2] + ext[2],
    )


def _recentre(geoms: tuple[GeomSpec, ...]) -> tuple[tuple[GeomSpec, ...], Vec3]:
    """Shift geoms so the body origin is their bounding-box centre; return them and half size."""
    bounds = [_geom_bounds(g, {}) for g in geoms]
    lo = [min(b[0][i] for b in bounds) for i in range(3)]
    hi = [max(b[1][i] for b in bounds) for i in range(3)]
    c = [(lo[i] + hi[i]) / 2 for i in range(3)]
    shifted = []
    for g in geoms:
        if g.fromto is not None:
            ft = tuple(round(g.fromto[i] - c[i % 3], 6) for i in range(6))
            shifted.append(GeomSpec(g.type, g.size, fromto=ft, color=g.color))
        else:
            pos = (round(g.pos[0] - c[0], 6), round(g.pos[1] - c[1], 6), round(g.pos[2] - c[2], 6))
            shifted.append(GeomSpec(g.type, g.size, pos=pos, color=g.color))
    half = tuple(round((hi[i] - lo[i]) / 2, 6) for i in range(3))
    return tuple(shifted), half  # type: ignore[return-value]


def _household(
    name: str,
    category: str,
    color: str,
    shape: str,
    geoms: tuple[GeomSpec, ...],
    round_: bool = False,
) -> ObjectSpec:
    geoms, half = _recentre(geoms)
    is_round = shape in ("sphere", "upright cylinder") and abs(half[0] - half[1]) < 1e-6
    axes = _round_axes(half[0]) if is_round else _box_axes(half[0], half[1])
    return ObjectSpec(
        kind="object",
        name=name,
        color=color,
        shape=shape,
        category=category,
        size="medium",
        geoms=geoms,
        half_extents=half,
        grasp_axes=axes,
        density=OBJECT_DENSITY,
        round=round_,
        grasp_z=geoms[0].pos[2] if geoms[0].fromto is None else geoms[0].fromto[2],
    )


def _g(type_: str, *size: float, pos: Vec3 = (0.0, 0.0, 0.0), color: str | None = None) -> GeomSpec:
    return GeomSpec(type_, tuple(size), pos=pos, color=color)


def _lying(type_: str, radius: float, half_length: float, color: str | None = None) -> GeomSpec:
    """A capsule or cylinder lying along x."""
    return GeomSpec(type_, (radius,), fromto=(-half_length, 0, 0, half_length, 0, 0), color=color)


def _household_catalog() -> dict[str, ObjectSpec]:
    items = [
        # fruit (slightly flattened ellipsoids rest without rolling away)
        _household(
            "apple", "fruit", "red", "sphere", (_g("ellipsoid", 0.032, 0.032, 0.029),), True
        ),
        _household(
            "orange", "fruit", "orange", "sphere", (_g("ellipsoid", 0.034, 0.034, 0.031),), True
        ),
        _household(
            "lemon", "fruit", "yellow", "oval", (_g("ellipsoid", 0.036, 0.025, 0.024),), True
        ),
        _household("banana", "fruit", "yellow", "long", (_lying("capsule", 0.016, 0.05),), True),
        _household(
            "pear",
            "fruit",
            "green",
            "sphere",
            (
                _g("ellipsoid", 0.03, 0.03, 0.024),
                _g("sphere", 0.014, pos=(0, 0, 0.022)),
                _g("cylinder", 0.02, 0.003, pos=(0, 0, -0.021)),  # flat base: stands upright
            ),
        ),
        _household(
            "plum", "fruit", "purple", "sphere", (_g("ellipsoid", 0.026, 0.026, 0.024),), True
        ),
        # toys
        _household(
            "toy car",
            "toy",
            "red",
            "box",
            (
                _g("box", 0.05, 0.024, 0.012, pos=(0, 0, 0.022)),
                _g("box", 0.025, 0.02, 0.01, pos=(-0.005, 0, 0.044), color="blue"),
                _g("cylinder", 0.01, 0.004, pos=(0.032, 0.026, 0.01), color="black"),
                _g("cylinder", 0.01, 0.004, pos=(-0.032, 0.026, 0.01), color="black"),
                _g("cylinder", 0.01, 0.004, pos=(0.032, -0.026, 0.01), color="black"),
                _g("cylinder", 0.01, 0.004, pos=(-0.032, -0.026, 0.01), color="black"),
            ),
        ),
        _household("ball", "toy", "blue", "sphere", (_g("sphere", 0.03),), True),
        _household(
            "rubber duck",
            "toy",
            "yellow",
            "duck",
            (
                _g("ellipsoid", 0.035, 0.026, 0.022),
                _g("sphere", 0.015, pos=(0.016, 0, 0.026)),
                _g("box", 0.008, 0.006, 0.003, pos=(0.034, 0, 0.026), color="orange"),
                _g("box", 0.026, 0.018, 0.003, pos=(0, 0, -0.019)),  # flat base: stands upright
            ),
        ),
        _household(
            "toy robot",
            "toy",
            "gray",
            "box",
            (_g("box", 0.022, 0.016, 0.026), _g("box", 0.014, 0.013, 0.012, pos=(0, 0, 0.038))),
        ),
        _household("dice", "toy", "white", "box", (_g("box", 0.02, 0.02, 0.02),)),
        _household(
            "teddy bear",
            "toy",
            "brown",
            "sphere",
            (
                _g("ellipsoid", 0.03, 0.026, 0.026),
                _g("sphere", 0.018, pos=(0, 0, 0.036)),
                _g("box", 0.022, 0.018, 0.003, pos=(0, 0, -0.023)),  # flat base: sits upright
            ),
        ),
        # dishes
        _household(
            "cup",
            "dishes",
            "white",
            "upright cylinder",
            (_g("cylinder", 0.03, 0.04), _g("box", 0.012, 0.004, 0.018, pos=(0.036, 0, 0.005))),
        ),
        _household("bowl", "dishes", "blue", "upright cylinder", (_g("cylinder", 0.045, 0.02),)),
        _household("plate", "dishes", "white", "upright cylinder", (_g("cylinder", 0.05, 0.008),)),
        _household("spoon", "dishes", "gray", "long", (_g("box", 0.06, 0.01, 0.006),)),
        # stationery
        _household("pencil", "stationery", "yellow", "long", (_lying("cylinder", 0.007, 0.07),)),
        _household("eraser", "stationery", "pink", "box", (_g("box", 0.025, 0.012, 0.008),)),
        _household("marker", "stationery", "black", "long", (_lying("cylinder", 0.009, 0.06),)),
        _household(
            "glue stick", "stationery", "purple", "upright cylinder", (_g("cylinder", 0.013, 0.04),)
        ),
        _household("stapler", "stationery", "black", "box", (_g("box", 0.06, 0.018, 0.02),)),
        _household("notebook", "stationery", "blue", "box", (_g("box", 0.06, 0.045, 0.006),)),
        # electronics and bathroom
        _household("phone", "electronics", "black", "box", (_g("box", 0.035, 0.07, 0.005),)),
        _household("remote", "electronics", "gray", "box", (_g("box", 0.02, 0.07, 0.01),)),
        _household("sponge", "cleaning", "yellow", "box", (_g("box", 0.04, 0.03, 0.015),)),
        _household("soap", "bathroom", "white", "box", (_g("box", 0.035, 0.022, 0.012),)),
    ]
    return {spec.name: spec for spec in items}


HOUSEHOLD = _household_catalog()
HOUSEHOLD_NAMES = tuple(HOUSEHOLD)
CATEGORIES = tuple(sorted({spec.category for spec in HOUSEHOLD.values()}))


def make_household(name: str) -> ObjectSpec:
    if name not in HOUSEHOLD:
        raise ValueError(f"unknown household object {name!r} (known: {', '.join(HOUSEHOLD_NAMES)})")
    return HOUSEHOLD[name]


# --- receptacles ----------------------------------------------------------------------------

RECEPTACLE_TYPES: dict[str, tuple[float, float, float]] = {
    # inner half x, inner half y, wall height
    "bin": (0.12, 0.12, 0.05),
    "tray": (0.14, 0.09, 0.025),
}
RECEPTACLE_COLORS = ("blue", "green", "red", "gray", "brown", "white")
WALL_HALF_THICKNESS = 0.005
FLOOR_HALF_THICKNESS = 0.004


def make_receptacle(shape: str, color: str = "gray") -> ObjectSpec:
    """An open box (floor and four walls) that objects are placed in."""
    if shape not in RECEPTACLE_TYPES:
        raise ValueError(f"unknown receptacle {shape!r} (known: {', '.join(RECEPTACLE_TYPES)})")
    if color not in COLORS:
        raise ValueError(f"unknown colour {color!r} (known: {', '.join(COLORS)})")
    ix, iy, height = RECEPTACLE_TYPES[shape]
    t, f = WALL_HALF_THICKNESS, FLOOR_HALF_THICKNESS
    hz = height / 2
    ox, oy = ix + 2 * t, iy + 2 * t
    geoms = (
        _g("box", ox, oy, f, pos=(0, 0, -hz + f)),
        _g("box", t, oy, hz, pos=(ix + t, 0, 0)),
        _g("box", t, oy, hz, pos=(-ix - t, 0, 0)),
        _g("box", ix, t, hz, pos=(0, iy + t, 0)),
        _g("box", ix, t, hz, pos=(0, -iy - t, 0)),
    )
    return ObjectSpec(
        kind="receptacle",
        name=f"{color} {shape}",
        color=color,
        shape=shape,
        category="receptacle",
        size="large",
        geoms=geoms,
        half_extents=(ox, oy, hz),
        grasp_axes=(),
        density=RECEPTACLE_DENSITY,
        interior=(ix, iy, -hz + 2 * f),
    )
