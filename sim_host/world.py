"""The MJCF of one scene, generated in code: table, gantry hand with two fingers, objects.

The hand is an abstract arm: one body with slide joints x, y, z and a yaw hinge, each driven
by a position servo with a force limit, so it stalls on obstacles instead of passing through
them. Two fingers slide along the hand's x axis under force-limited position servos; objects
are held only by finger contact friction. There are no equality constraints and no welds.
"""

from __future__ import annotations

from collections.abc import Sequence
from xml.sax.saxutils import quoteattr

from sim_host import constants as C
from sim_host.catalog import COLORS, GeomSpec, ObjectSpec

HAND_JOINTS = ("hand_x", "hand_y", "hand_z", "hand_yaw")
FINGER_JOINTS = ("finger_left", "finger_right")
FINGER_GEOMS = ("finger_left", "finger_right")
HAND_GEOMS = ("palm", "finger_left", "finger_right")
TABLE_GEOM = "table"
FLOOR_GEOM = "floor"
CAMERAS = ("top", "front")
OFFSCREEN_SIZE = (1280, 960)


def body_name(index: int) -> str:
    """MuJoCo body name of the object with id ``index`` (ids count from 1)."""
    return f"obj_{index}"


def _f(values: Sequence[float]) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _rgba(color: str) -> str:
    return _f(COLORS[color])


def _geom_xml(name: str, geom: GeomSpec, spec: ObjectSpec) -> str:
    color = geom.color or spec.color
    friction = C.ROUND_FRICTION if spec.round else C.OBJECT_FRICTION
    condim = 6 if spec.round else 3
    attrs = [
        f'name="{name}"',
        f'type="{geom.type}"',
        f'rgba="{_rgba(color)}"',
        f'friction="{_f(friction)}"',
        f'condim="{condim}"',
        f'density="{spec.density:g}"',
        f'solref="{_f(C.OBJECT_SOLREF)}"',
    ]
    if geom.mesh:
        attrs.append(f'mesh="{geom.mesh}"')
    else:
        attrs.append(f'size="{_f(geom.size)}"')
    if geom.fromto is not None:
        attrs.append(f'fromto="{_f(geom.fromto)}"')
    else:
        attrs.append(f'pos="{_f(geom.pos)}"')
    return f"<geom {' '.join(attrs)}/>"


def _object_xml(index: int, spec: ObjectSpec) -> str:
    name = body_name(index)
    geoms = "\n      ".join(_geom_xml(f"{name}_g{k}", g, spec) for k, g in enumerate(spec.geoms))
    # bodies start far below the floor-free zone; the env sets their real pose at reset
    z = 1.0 + 0.2 * index
    return f"""
    <body name="{name}" pos="0 0 {z:g}">
      <freejoint name="{name}"/>
      {geoms}
    </body>"""


def _hand_xml() -> str:
    t, w, tip, reach = (
        C.FINGER_HALF_THICKNESS,
        C.FINGER_HALF_WIDTH,
        C.FINGER_TIP_DEPTH,
        C.FINGER_REACH,
    )
    palm = C.PALM_HALF
    finger_half_h = (tip + reach + 2 * palm[2]) / 2
    finger_z = -tip + finger_half_h
    palm_z = reach + palm[2]
    pad = (
        f'condim="4" friction="{_f(C.FINGER_FRICTION)}" solref="{_f(C.FINGER_SOLREF)}" '
        'rgba="0.3 0.3 0.32 1"'
    )

    def joint(
        name: str, axis: str, rng: tuple[float, float], damping: float, extra: str = ""
    ) -> str:
        return (
            f'<joint name="{name}" type="slide" axis="{axis}" range="{_f(rng)}" '
            f'damping="{damping:g}" {extra}/>'
        )

    return f"""
    <body name="hand" pos="0 0 0" gravcomp="1">
      <inertial pos="0 0 {palm_z:g}" mass="{C.HAND_MASS:g}" diaginertia="1e-3 1e-3 1e-3"/>
      {joint("hand_x", "1 0 0", C.HAND_RANGE_X, C.HAND_JOINT_DAMPING)}
      {joint("hand_y", "0 1 0", C.HAND_RANGE_Y, C.HAND_JOINT_DAMPING)}
      {joint("hand_z", "0 0 1", C.HAND_RANGE_Z, C.HAND_JOINT_DAMPING)}
      <joint name="hand_yaw" type="hinge" axis="0 0 1" range="{_f(C.HAND_RANGE_YAW)}"
             damping="{C.YAW_JOINT_DAMPING:g}" armature="{C.YAW_ARMATURE:g}"/>
      <geom name="palm" type="box" size="{_f(palm)}" pos="0 0 {palm_z:g}" rgba="0.2 0.2 0.22 1"
            friction="{_f(C.OBJECT_FRICTION)}"/>
      <geom name="wrist" type="cylinder" size="0.018 0.03" pos="0 0 {palm_z + palm[2] + 0.03:g}"
            rgba="0.25 0.25 0.28 1" contype="0" conaffinity="0"/>
      <site name="tcp" pos="0 0 0" size="0.004" rgba="1 0 0 0.6" group="4"/>
      <body name="finger_left" pos="0 0 0" gravcomp="1">
        <inertial pos="0 0 {finger_z:g}" mass="{C.FINGER_MASS:g}" diaginertia="1e-5 1e-5 1e-5"/>
        <joint name="finger_left" type="slide" axis="-1 0 0" range="0 {C.MAX_FINGER_OPENING:g}"
               damping="{C.FINGER_DAMPING:g}" armature="{C.FINGER_ARMATURE:g}"/>
        <geom name="finger_left" type="box" size="{t:g} {w:g} {finger_half_h:g}"
              pos="{-t:g} 0 {finger_z:g}" {pad}/>
      </body>
      <body name="finger_right" pos="0 0 0" gravcomp="1">
        <inertial pos="0 0 {finger_z:g}" mass="{C.FINGER_MASS:g}" diaginertia="1e-5 1e-5 1e-5"/>
        <joint name="finger_right" type="slide" axis="1 0 0" range="0 {C.MAX_FINGER_OPENING:g}"
               damping="{C.FINGER_DAMPING:g}" armature="{C.FINGER_ARMATURE:g}"/>
        <geom name="finger_right" type="box" size="{t:g} {w:g} {finger_half_h:g}"
              pos="{t:g} 0 {finger_z:g}" {pad}/>
      </body>
    </body>"""


def _actuators_xml() -> str:
    lines = []
    for name, rng in zip(
        HAND_JOINTS[:3], (C.HAND_RANGE_X, C.HAND_RANGE_Y, C.HAND_RANGE_Z), strict=True
    ):
        lines.append(
            f'<position name="{name}" joint="{name}" kp="{C.HAND_KP:g}" kv="{C.HAND_KV:g}" '
            f'ctrlrange="{_f(rng)}" '
            f'forcerange="{-C.HAND_FORCE_LIMIT:g} {C.HAND_FORCE_LIMIT:g}"/>'
        )
    lines.append(
        f'<position name="hand_yaw" joint="hand_yaw" kp="{C.YAW_KP:g}" kv="{C.YAW_KV:g}" '
        f'ctrlrange="{_f(C.HAND_RANGE_YAW)}" '
        f'forcerange="{-C.YAW_TORQUE_LIMIT:g} {C.YAW_TORQUE_LIMIT:g}"/>'
    )
    for name in FINGER_JOINTS:
        lines.append(
            f'<position name="{name}" joint="{name}" kp="{C.FINGER_KP:g}" '
            f'ctrlrange="{C.FINGER_CLOSE_TARGET:g} {C.MAX_FINGER_OPENING:g}" '
            f'forcerange="{-C.FINGER_FORCE:g} {C.FINGER_FORCE:g}"/>'
        )
    return "\n    ".join(lines)


def _meshes_xml(specs: Sequence[ObjectSpec]) -> str:
    seen: dict[str, tuple[float, ...]] = {}
    for spec in specs:
        seen.update(spec.meshes)
    return "\n    ".join(f'<mesh name="{n}" vertex="{_f(v)}"/>' for n, v in sorted(seen.items()))


def build_mjcf(specs: Sequence[ObjectSpec], model_name: str = "tabletalk") -> str:
    """The MJCF text of a world holding ``specs`` as objects obj_1, obj_2, ... (in order)."""
    objects = "".join(_object_xml(i + 1, spec) for i, spec in enumerate(specs))
    hx, hy, th = C.TABLE_HALF_X, C.TABLE_HALF_Y, C.TABLE_THICKNESS / 2
    off_w, off_h = OFFSCREEN_SIZE
    return f"""<mujoco model={quoteattr(model_name)}>
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{C.TIMESTEP:g}" integrator="implicitfast" cone="pyramidal"
          impratio="{C.IMPRATIO:g}" iterations="{C.SOLVER_ITERATIONS}"
          ls_iterations="{C.SOLVER_LS_ITERATIONS}"/>
  <visual>
    <global offwidth="{off_w}" offheight="{off_h}"/>
    <quality shadowsize="1024"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.5 0.5 0.5" specular="0.05 0.05 0.05"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.82 0.74 0.62" rgb2="0.78 0.70 0.58"/>
    <material name="table" texture="grid" texrepeat="8 6"/>
    {_meshes_xml(specs)}
  </asset>
  <contact>
    <exclude body1="finger_left" body2="finger_right"/>
  </contact>
  <worldbody>
    <light name="sun" pos="0.3 -0.4 1.5" dir="-0.2 0.25 -1" diffuse="0.5 0.5 0.5"
           castshadow="true"/>
    <camera name="top" pos="0 0 1.15" xyaxes="1 0 0 0 1 0" fovy="38"/>
    <camera name="front" pos="0 -0.95 0.75" xyaxes="1 0 0 0 0.62 0.785" fovy="45"/>
    <geom name="{TABLE_GEOM}" type="box" size="{hx:g} {hy:g} {th:g}" pos="0 0 {-th:g}"
          material="table" friction="{_f(C.TABLE_FRICTION)}"/>
    <geom name="{FLOOR_GEOM}" type="plane" size="2 2 0.1" pos="0 0 {C.FLOOR_Z:g}"
          rgba="0.35 0.35 0.38 1"/>
    {_hand_xml()}
    {objects}
  </worldbody>
  <actuator>
    {_actuators_xml()}
  </actuator>
</mujoco>
"""
