"""The workcell as a MuJoCo scene: table, workpieces, a UR10e, the person's forearms and cameras.

:func:`scene_xml` writes an MJCF string from a :class:`~forehand.hrc.cell.workcell.Workcell` (and an
optional :class:`Appearance` for domain randomisation); :class:`SimScene` owns the compiled
model, poses the arm (kinematically: joint angles in, no dynamics) and the hands (mocap bodies),
and renders any camera offscreen. Rendering runs headless on the CPU through EGL (Mesa llvmpipe).

The arm is written from Universal Robots' published DH parameters: each link is a body with a
hinge about its local z, and the next link sits inside ``<frame pos="a 0 d" euler="alpha 0 0">``,
so the ``flange`` site is exactly the DH product ``Rz(q) Tz(d) Tx(a) Rx(alpha)`` of the six
joints, mounted at ``RobotConfig.base_position`` turned by ``base_yaw`` about z.

Cameras: MuJoCo cameras look along their -z with y up; our optical frame (camera.py) has z
forward and y down, so the MuJoCo camera axes are the optical x, -y and -z. The ``overhead``
camera reproduces ``CameraConfig`` exactly (position, orientation, vertical field of view), so
its images agree with :meth:`Camera.project` to a pixel.

The pick-to-light cue (see :func:`forehand.hrc.sim.people.cue_schedule` for why it exists): every
workpiece has a lamp, a thin square plate ``CUE_HALO`` wider than the piece on each side, lying
under it on the table. :meth:`SimScene.set_cue` lights a workpiece for a hand: the piece and
its plate turn the hand's self-lit colour (``CUE_RGBS``: cyan for the left hand, magenta for
the right, fixed, not randomised, so that the colour says which hand), seen as a bright square
about twice the piece's side; a dark lamp is fully transparent and the piece has its own
(randomised) colour, so a scene without lit pieces renders exactly as one without lamps. The
cue changes only ``geom_rgba`` and ``geom_matid`` of the compiled model, frame by frame.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from types import ModuleType

import numpy as np

from forehand.hrc.arm.dh import UR10E_A, UR10E_ALPHA, UR10E_D
from forehand.hrc.cell.camera import extrinsics
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.sim.people import CUE_OFF

# Visual only: joint housing radius per link and the lateral tube offsets of the real arm
# (along the shoulder / elbow axes), which the DH parameters fold into d4.
_LINK_RADIUS = (0.075, 0.075, 0.06, 0.048, 0.048, 0.045)
_SHOULDER_OFFSET = 0.176
_ELBOW_OFFSET = 0.137
_UR_BLUE = (0.36, 0.62, 0.80)
_UR_GREY = (0.78, 0.79, 0.80)

HIDDEN = (0.0, 0.0, -50.0)  # where a hidden hand goes: far below the floor
FOREARM_RADIUS = 0.032
PALM_HALF_LENGTH = 0.05  # palm centre to wrist, along the hand
HANDS = ("left", "right")
MARKER_RADIUS = 0.012
MARKER_RGB = (1.0, 0.0, 1.0)
# The pick-to-light colours, per hand (0 left, 1 right): saturated, self-lit, and away from
# the workpiece palette's muted hues so a lit piece is unmistakable at 160x120.
CUE_RGBS = ((0.0, 0.9, 1.0), (1.0, 0.1, 0.75))
CUE_HALO = 0.025  # metres the lamp plate sticks out beyond the workpiece on each side
CUE_PLATE_HEIGHT = 0.002  # the plate's thickness; it lies on the table top, under the piece

_PALETTE = (
    (0.85, 0.25, 0.20),
    (0.20, 0.55, 0.85),
    (0.95, 0.75, 0.15),
    (0.30, 0.70, 0.35),
    (0.60, 0.35, 0.75),
    (0.95, 0.50, 0.15),
    (0.15, 0.70, 0.70),
    (0.85, 0.40, 0.60),
)


def _mujoco() -> ModuleType:
    """Import mujoco with headless EGL rendering unless the user chose another GL backend."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    return mujoco


# Side of the key light's shadow map (MuJoCo's default is 4096). On the CPU (Mesa llvmpipe)
# the shadow pass is most of a shadowed frame: about 40 ms a frame at 1024 against 50 ms at
# 2048 and 12 ms without shadows (benchmarks/render_speed.py), and at our image sizes (up to
# 640 x 480) a finer map shows no more.
SHADOW_MAP_SIZE = 1024


@dataclass(frozen=True)
class Appearance:
    """Colours and light of a rendered scene (the domain-randomised part)."""

    table_rgb: tuple[float, float, float] = (0.55, 0.42, 0.30)
    skin_rgb: tuple[float, float, float] = (0.87, 0.68, 0.55)
    floor_rgb: tuple[float, float, float] = (0.35, 0.36, 0.38)
    light_intensity: float = 0.7  # diffuse of the key light, 0..1
    light_direction: tuple[float, float, float] = (0.3, 0.4, -1.0)  # world, pointing down
    workpiece_rgbs: tuple[tuple[float, float, float], ...] = _PALETTE  # cycled over the pieces
    shadows: bool = True  # the key light's shadows: about 3/4 of a frame's CPU rendering time

    def __post_init__(self) -> None:
        for name in ("table_rgb", "skin_rgb", "floor_rgb", "light_direction"):
            value = tuple(float(v) for v in getattr(self, name))
            if len(value) != 3:
                raise ValueError(f"appearance.{name} must have 3 numbers, got {value!r}")
            object.__setattr__(self, name, value)
        colours = tuple(tuple(float(v) for v in rgb) for rgb in self.workpiece_rgbs)
        if not colours or any(len(rgb) != 3 for rgb in colours):
            raise ValueError("appearance.workpiece_rgbs must be a non-empty list of RGB triples")
        object.__setattr__(self, "workpiece_rgbs", colours)
        for rgb in (self.table_rgb, self.skin_rgb, self.floor_rgb, *colours):
            if not all(0.0 <= v <= 1.0 for v in rgb):
                raise ValueError(f"appearance: colour components must be in [0, 1], got {rgb}")
        if not 0.0 <= self.light_intensity <= 1.0:
            raise ValueError(
                f"appearance.light_intensity must be in [0, 1], got {self.light_intensity}"
            )
        if not self.light_direction[2] < 0:
            raise ValueError("appearance.light_direction must point down (negative z)")


def random_appearance(rng: np.random.Generator, num_workpieces: int = len(_PALETTE)) -> Appearance:
    """A random but plausible appearance: wood-to-grey tables, a range of skin tones."""
    tone = rng.uniform()  # light to dark skin along one line
    skin = np.array([0.95, 0.78, 0.66]) * (1 - tone) + np.array([0.36, 0.23, 0.16]) * tone
    table = rng.uniform([0.3, 0.25, 0.2], [0.8, 0.7, 0.6])
    hues = rng.permutation(len(_PALETTE))
    jitter = rng.uniform(-0.1, 0.1, size=(num_workpieces, 3))
    pieces = [
        np.clip(np.array(_PALETTE[hues[i % len(hues)]]) + jitter[i], 0, 1)
        for i in range(num_workpieces)
    ]
    direction = (*rng.uniform(-0.6, 0.6, size=2), -1.0)
    return Appearance(
        table_rgb=tuple(table),
        skin_rgb=tuple(np.clip(skin + rng.uniform(-0.04, 0.04, 3), 0, 1)),
        floor_rgb=tuple(rng.uniform(0.2, 0.5, 3)),
        light_intensity=float(rng.uniform(0.45, 0.95)),
        light_direction=direction,
        workpiece_rgbs=tuple(tuple(c) for c in pieces),
    )


@dataclass(frozen=True)
class HandPose:
    """A hand's palm centre (world metres) and where its forearm comes from.

    The hand points from the wrist along the forearm direction (elbow -> palm), turned by
    ``yaw`` radians about the world z (wrist deviation; 0 keeps the hand in line with the
    forearm). ``elbow`` None puts the elbow at the person's default, behind the table's -y edge.
    """

    position: tuple[float, float, float]
    yaw: float = 0.0
    elbow: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _vector3(self.position, "hand position"))
        if self.elbow is not None:
            object.__setattr__(self, "elbow", _vector3(self.elbow, "hand elbow"))


def _vector3(value, name: str) -> tuple[float, float, float]:
    value = tuple(float(v) for v in np.asarray(value).reshape(-1))
    if len(value) != 3 or not all(math.isfinite(v) for v in value):
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    return value


def default_elbow(workcell: Workcell, hand: str) -> np.ndarray:
    """The person's elbow when a HandPose gives none: behind the -y edge, beside the body."""
    side = -1.0 if hand == "left" else 1.0  # facing +y, the person's right hand is at +x
    return np.array([0.22 * side, -workcell.table.width / 2 - 0.22, 0.03])


# ---------------------------------------------------------------------------------------------
# MJCF
# ---------------------------------------------------------------------------------------------


def _f(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.atleast_1d(values))


def _rgba(rgb, alpha: float = 1.0) -> str:
    return _f((*rgb, alpha))


def mujoco_camera_axes(position, look_at, up) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo ``xyaxes`` (x right, y up; it looks along -z) of our optical camera."""
    R, _ = extrinsics(position, look_at, up)  # rows: optical x (right), y (down), z (forward)
    return R[0], -R[1]


def _camera_xml(name: str, position, look_at, up, fovy: float) -> str:
    x, y = mujoco_camera_axes(position, look_at, up)
    return (
        f'<camera name="{name}" mode="fixed" pos="{_f(position)}" '
        f'xyaxes="{_f(x)} {_f(y)}" fovy="{fovy:.9g}"/>'
    )


def side_camera(workcell: Workcell) -> tuple[tuple, tuple, tuple]:
    """(position, look_at, up) of the ``side`` camera: from the +x end, over the person's side."""
    t = workcell.table
    return (t.length / 2 + 1.1, -t.width / 2 - 0.9, 0.9), (0.0, 0.1, 0.0), (0.0, 0.0, 1.0)


def _table_xml(workcell: Workcell, rgb) -> str:
    t = workcell.table
    top = 0.03
    leg = (t.height - top) / 2
    legs = "".join(
        f'<geom name="table_leg{i}" type="box" size="0.03 0.03 {leg:.9g}" '
        f'pos="{_f((sx * (t.length / 2 - 0.06), sy * (t.width / 2 - 0.06), -top - leg))}" '
        f'rgba="{_rgba(np.multiply(rgb, 0.7))}"/>'
        for i, (sx, sy) in enumerate(((-1, -1), (-1, 1), (1, -1), (1, 1)))
    )
    return (
        f'<body name="table"><geom name="table_top" type="box" '
        f'size="{_f((t.length / 2, t.width / 2, top / 2))}" pos="0 0 {-top / 2:.9g}" '
        f'rgba="{_rgba(rgb)}"/>{legs}</body>'
    )


def _workpieces_xml(workcell: Workcell, colours) -> str:
    """Each workpiece (``wp_<name>``) and its dark, transparent cue lamp (``cue_<name>``)."""
    out = []
    for i, piece in enumerate(workcell.workpieces):
        half = (piece.size / 2, piece.size / 2, piece.height / 2)
        plate = (piece.size / 2 + CUE_HALO, piece.size / 2 + CUE_HALO, CUE_PLATE_HEIGHT / 2)
        out.append(
            f'<geom name="wp_{piece.name}" type="box" size="{_f(half)}" '
            f'pos="{_f((*piece.position, piece.height / 2))}" '
            f'rgba="{_rgba(colours[i % len(colours)])}"/>'
            f'<geom name="cue_{piece.name}" type="box" size="{_f(plate)}" '
            f'pos="{_f((*piece.position, CUE_PLATE_HEIGHT / 2))}" rgba="0 0 0 0" '
            f'material="cue" contype="0" conaffinity="0"/>'
        )
    return "".join(out)


def _fovy(camera) -> float:
    """The vertical field of view to render with: a calibrated camera's from its fy (MuJoCo's
    camera has no principal-point offset or distortion: a rendering of it is approximate)."""
    if camera.intrinsics is None:
        return camera.fovy_degrees
    return math.degrees(2.0 * math.atan(0.5 * camera.height / camera.intrinsics[1]))


def _base_orientation(robot) -> str:
    """The base body's MJCF orientation: the calibrated rotation vector, else the yaw."""
    if robot.base_rotation is None:
        return f'euler="0 0 {robot.base_yaw:.17g}"'
    r = np.asarray(robot.base_rotation, dtype=np.float64)
    angle = float(np.linalg.norm(r))
    axis = r / angle if angle > 0 else np.array([0.0, 0.0, 1.0])
    return f'axisangle="{_f(axis)} {angle:.17g}"'


def _link_geoms(i: int) -> str:
    """Geoms of link i in its own joint frame: the joint housing and the tube to joint i+1."""
    r = _LINK_RADIUS[i]
    a, d = UR10E_A[i], UR10E_D[i]
    z0 = {1: _SHOULDER_OFFSET, 2: _SHOULDER_OFFSET - _ELBOW_OFFSET}.get(i, 0.0)  # tube offsets
    housing_from, housing_to = (0.0, -r), (0.0, r)
    if i == 1:
        housing_from = (0.0, -r * 0.8)
        housing_to = (0.0, z0)
    elif i == 2:
        housing_from, housing_to = (0.0, z0), (0.0, _SHOULDER_OFFSET)
    geoms = [
        f'<geom name="link{i + 1}_joint" type="cylinder" size="{r:.9g}" '
        f'fromto="0 0 {housing_from[1]:.9g} 0 0 {housing_to[1]:.9g}" rgba="{_rgba(_UR_BLUE)}"/>'
    ]
    if abs(a) > 0 or abs(d) > 0:
        tube_r = 0.8 * r if abs(a) > 0 else r * 0.95
        geoms.append(
            f'<geom name="link{i + 1}" type="capsule" size="{tube_r:.9g}" '
            f'fromto="0 0 {z0:.9g} {a:.9g} 0 {d if abs(a) == 0 else z0:.9g}" '
            f'rgba="{_rgba(_UR_GREY)}"/>'
        )
    if i == 2:  # the wrist-1 housing sits at the forearm's end, between the two tube planes
        geoms.append(
            f'<geom name="wrist1_housing" type="cylinder" size="{_LINK_RADIUS[3]:.9g}" '
            f'fromto="{a:.9g} 0 {z0 - 0.05:.9g} {a:.9g} 0 {UR10E_D[3] + 0.03:.9g}" '
            f'rgba="{_rgba(_UR_BLUE)}"/>'
        )
    return "".join(geoms)


def _robot_xml(workcell: Workcell) -> str:
    robot = workcell.robot
    base = np.asarray(robot.base_position, dtype=float)
    pedestal = base[2] + workcell.table.height  # from the floor up to the base
    inner = '<site name="flange" size="0.01" rgba="1 0 0 1"/>'
    inner += '<geom name="flange_disc" type="cylinder" size="0.04 0.008" pos="0 0 -0.008" rgba="0.2 0.2 0.22 1"/>'
    for i in reversed(range(6)):
        frame = (
            f'<frame pos="{_f((UR10E_A[i], 0.0, UR10E_D[i]))}" euler="{UR10E_ALPHA[i]:.17g} 0 0">'
            f"{inner}</frame>"
        )
        inner = (
            f'<body name="link{i + 1}"><joint name="joint{i + 1}" type="hinge" axis="0 0 1" '
            f'range="-6.283185307 6.283185307"/>{_link_geoms(i)}{frame}</body>'
        )
    return (
        f'<body name="robot_base" pos="{_f(base)}" {_base_orientation(robot)}>'
        f'<geom name="pedestal" type="cylinder" size="0.09 {pedestal / 2:.9g}" '
        f'pos="0 0 {-pedestal / 2 - 0.005:.9g}" rgba="0.25 0.25 0.28 1"/>'
        f'<geom name="base_flange" type="cylinder" size="0.095 0.01" pos="0 0 -0.005" '
        f'rgba="{_rgba(_UR_GREY)}"/>{inner}</body>'
    )


def _markers_xml(markers) -> str:
    return "".join(
        f'<geom name="marker{i}" type="sphere" size="{MARKER_RADIUS}" pos="{_f(_vector3(p, f"markers[{i}]"))}" '
        f'material="marker" contype="0" conaffinity="0"/>'
        for i, p in enumerate(markers)
    )


def _hand_xml(hand: str, skin) -> str:
    """A forearm (capsule, resized on every pose) and a palm with four fingers and a thumb."""
    rgba = _rgba(skin)
    thumb_side = 1.0 if hand == "right" else -1.0  # palm down: the right thumb is on the left
    fingers = "".join(
        f'<geom name="{hand}_finger{k}" type="capsule" size="0.0085" '
        f'fromto="{PALM_HALF_LENGTH - 0.005:.9g} {y:.9g} 0 {PALM_HALF_LENGTH + length:.9g} {y:.9g} -0.01" '
        f'rgba="{rgba}"/>'
        for k, (y, length) in enumerate(
            ((-0.03, 0.055), (-0.01, 0.07), (0.01, 0.072), (0.03, 0.06))
        )
    )
    thumb = (
        f'<geom name="{hand}_thumb" type="capsule" size="0.01" '
        f'fromto="-0.015 {0.035 * thumb_side:.9g} -0.005 0.03 {0.075 * thumb_side:.9g} -0.012" '
        f'rgba="{rgba}"/>'
    )
    return (
        f'<body name="{hand}_forearm" mocap="true" pos="{_f(HIDDEN)}">'
        f'<geom name="{hand}_forearm" type="capsule" size="{FOREARM_RADIUS} 0.1" rgba="{rgba}"/></body>'
        f'<body name="{hand}_hand" mocap="true" pos="{_f(HIDDEN)}">'
        f'<geom name="{hand}_palm" type="ellipsoid" size="{PALM_HALF_LENGTH} 0.045 0.016" '
        f'rgba="{rgba}"/>{fingers}{thumb}</body>'
    )


def scene_xml(
    workcell: Workcell,
    appearance: Appearance | None = None,
    offscreen: tuple[int, int] = (1280, 960),
    markers: Sequence[Sequence[float]] = (),
) -> str:
    """The MJCF of the workcell. ``offscreen`` (width, height) bounds the renderable image.

    ``markers`` adds small self-lit magenta spheres (``marker0``, ...) at world points: for
    checking the cameras and for drawing points (forecasts, targets) into the images.
    """
    look = appearance or Appearance()
    cam = workcell.camera
    off_w, off_h = max(offscreen[0], cam.width), max(offscreen[1], cam.height)
    light = np.asarray(look.light_direction) / np.linalg.norm(look.light_direction)
    ambient = 0.25 + 0.15 * look.light_intensity
    return f"""<mujoco model="forehand_workcell">
  <compiler angle="radian"/>
  <option gravity="0 0 0"/>
  <visual>
    <global offwidth="{off_w}" offheight="{off_h}"/>
    <headlight ambient="{_f([ambient] * 3)}" diffuse="0.25 0.25 0.25" specular="0.05 0.05 0.05"/>
    <map znear="0.005" zfar="20"/>
    <quality shadowsize="{SHADOW_MAP_SIZE}"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.62 0.66 0.70" rgb2="0.30 0.32 0.35"
      width="64" height="64"/>
    <material name="marker" rgba="{_rgba(MARKER_RGB)}" emission="1" specular="0"/>
    <material name="cue" rgba="1 1 1 1" emission="1" specular="0"/>
  </asset>
  <worldbody>
    <light name="key" directional="true" castshadow="{str(look.shadows).lower()}" pos="{_f(-2 * light)}"
      dir="{_f(light)}" diffuse="{_f([look.light_intensity] * 3)}" specular="0.1 0.1 0.1"/>
    <geom name="floor" type="plane" size="12 12 0.05" pos="0 0 {-workcell.table.height:.9g}"
      rgba="{_rgba(look.floor_rgb)}"/>
    {_table_xml(workcell, look.table_rgb)}
    {_workpieces_xml(workcell, look.workpiece_rgbs)}
    {_robot_xml(workcell)}
    {"".join(_hand_xml(hand, look.skin_rgb) for hand in HANDS)}
    {_markers_xml(markers)}
    {_camera_xml("overhead", cam.position, cam.look_at, cam.up, _fovy(cam))}
    {_camera_xml("side", *side_camera(workcell), 50.0)}
  </worldbody>
</mujoco>
"""


# ---------------------------------------------------------------------------------------------
# The simulated scene
# ---------------------------------------------------------------------------------------------


def _gl_error_message(error: Exception) -> str:
    import sys

    wanted = os.environ.get("MUJOCO_GL", "")
    context = sys.modules.get("mujoco.rendering.classic.gl_context")
    used = getattr(context, "_MUJOCO_GL", wanted) or "glfw"
    message = (
        f"offscreen rendering with MUJOCO_GL={used} failed ({error}). Headless rendering on the "
        "CPU needs Mesa's EGL driver: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri "
        "(or MUJOCO_GL=osmesa with libosmesa6, or MUJOCO_GL=glfw with a display)"
    )
    if used != (wanted or "glfw"):
        message += (
            f". mujoco was imported before MUJOCO_GL={wanted} was set: set it in the "
            "environment, or import mujoco only through forehand.hrc.sim.scene"
        )
    return message


@dataclass
class _HandGeoms:
    forearm_body: int
    hand_body: int
    forearm_geom: int
    pose: HandPose | None = None


@dataclass(eq=False)
class SimScene:
    """A compiled workcell: pose the arm and the hands, render cameras, read the flange pose."""

    workcell: Workcell
    appearance: Appearance | None = None
    markers: Sequence[Sequence[float]] = ()
    _renderers: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        mujoco = self._mj = _mujoco()
        self.xml = scene_xml(self.workcell, self.appearance, markers=self.markers)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        name = lambda kind, n: mujoco.mj_name2id(self.model, kind, n)  # noqa: E731
        body, geom = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM
        self._hands = {
            hand: _HandGeoms(
                int(self.model.body_mocapid[name(body, f"{hand}_forearm")]),
                int(self.model.body_mocapid[name(body, f"{hand}_hand")]),
                name(geom, f"{hand}_forearm"),
            )
            for hand in HANDS
        }
        self._qpos = np.array(
            [
                self.model.jnt_qposadr[name(mujoco.mjtObj.mjOBJ_JOINT, f"joint{i + 1}")]
                for i in range(6)
            ]
        )
        self._flange = name(mujoco.mjtObj.mjOBJ_SITE, "flange")
        pieces = [piece.name for piece in self.workcell.workpieces]
        self._pieces = np.array([name(geom, f"wp_{n}") for n in pieces], dtype=int)
        self._lamps = np.array([name(geom, f"cue_{n}") for n in pieces], dtype=int)
        self._piece_rgba = self.model.geom_rgba[self._pieces].copy()  # the unlit colours
        self._cue_material = name(mujoco.mjtObj.mjOBJ_MATERIAL, "cue")
        self._cue = np.full(len(pieces), CUE_OFF, dtype=np.int8)
        self.set_robot(self.workcell.robot.home_joints)

    # -- posing ------------------------------------------------------------------------------

    def set_robot(self, q) -> None:
        """Joint angles (6,) in radians; kinematic (no dynamics)."""
        q = np.asarray(q, dtype=np.float64).reshape(-1)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ValueError(f"robot joints must be 6 finite angles, got {q}")
        self.data.qpos[self._qpos] = q
        self._update()

    @property
    def robot_joints(self) -> np.ndarray:
        return self.data.qpos[self._qpos].copy()

    def set_hands(self, left: HandPose | None, right: HandPose | None) -> None:
        """Place (or hide, with None) the person's left and right forearm and hand."""
        for hand, pose in zip(HANDS, (left, right)):
            self._place_hand(hand, pose)
        self._update()

    def set_cue(self, lit: Sequence[int]) -> None:
        """Light the workpieces: ``lit[w]`` is ``CUE_OFF`` (-1, dark) or the hand (0 left, 1
        right) whose colour workpiece ``w`` and its lamp show (one row of ``cue_schedule``)."""
        lit = np.asarray(lit).reshape(-1)
        if len(lit) != len(self._pieces) or not np.isin(lit, (CUE_OFF, 0, 1)).all():
            raise ValueError(
                f"cue must give -1, 0 or 1 for each of the {len(self._pieces)} workpieces, "
                f"got {lit.tolist()}"
            )
        for w, hand in enumerate(lit.astype(int)):
            piece, lamp = self._pieces[w], self._lamps[w]
            if hand == CUE_OFF:
                self.model.geom_rgba[piece] = self._piece_rgba[w]
                self.model.geom_matid[piece] = -1
                self.model.geom_rgba[lamp] = 0.0  # transparent: drawn as if it were not there
            else:
                rgba = (*CUE_RGBS[hand], 1.0)
                self.model.geom_rgba[piece] = rgba
                self.model.geom_matid[piece] = self._cue_material  # self-lit, like a lamp
                self.model.geom_rgba[lamp] = rgba
        self._cue = lit.astype(np.int8)

    @property
    def cue(self) -> np.ndarray:
        """The current cue state, one value per workpiece (see :meth:`set_cue`)."""
        return self._cue.copy()

    def _update(self) -> None:
        # Positions only: bodies and geoms (kinematics), then cameras and lights (camlight).
        self._mj.mj_kinematics(self.model, self.data)
        self._mj.mj_camlight(self.model, self.data)

    def _place_hand(self, hand: str, pose: HandPose | None) -> None:
        geoms = self._hands[hand]
        geoms.pose = pose
        if pose is None:
            for body in (geoms.forearm_body, geoms.hand_body):
                self.data.mocap_pos[body] = HIDDEN
            return
        palm = np.asarray(pose.position)
        elbow = (
            np.asarray(pose.elbow) if pose.elbow is not None else default_elbow(self.workcell, hand)
        )
        forearm_dir = _unit(palm - elbow, fallback=(0.0, 1.0, 0.0))
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        hand_dir = np.array(
            [
                c * forearm_dir[0] - s * forearm_dir[1],
                s * forearm_dir[0] + c * forearm_dir[1],
                forearm_dir[2],
            ]
        )
        wrist = palm - PALM_HALF_LENGTH * hand_dir
        self.data.mocap_pos[geoms.hand_body] = palm
        self.data.mocap_quat[geoms.hand_body] = self._quat(_frame_along_x(hand_dir))
        axis = wrist - elbow
        length = float(np.linalg.norm(axis))
        self.model.geom_size[geoms.forearm_geom, 1] = max(length / 2, 1e-3)
        self.model.geom_rbound[geoms.forearm_geom] = length / 2 + FOREARM_RADIUS
        self.data.mocap_pos[geoms.forearm_body] = (wrist + elbow) / 2
        z = _unit(axis, fallback=forearm_dir)
        self.data.mocap_quat[geoms.forearm_body] = self._quat(_frame_along_x(z)[:, [1, 2, 0]])

    def hand_pose(self, hand: str) -> HandPose | None:
        return self._hands[hand].pose

    def _quat(self, rotation: np.ndarray) -> np.ndarray:
        quat = np.empty(4)
        self._mj.mju_mat2Quat(quat, np.ascontiguousarray(rotation).reshape(-1))
        return quat

    # -- reading -----------------------------------------------------------------------------

    def flange_pose(self) -> np.ndarray:
        """4x4 world pose of the tool flange (the DH frame 6)."""
        pose = np.eye(4)
        pose[:3, :3] = self.data.site_xmat[self._flange].reshape(3, 3)
        pose[:3, 3] = self.data.site_xpos[self._flange]
        return pose

    def render(
        self, camera: str = "overhead", width: int | None = None, height: int | None = None
    ) -> np.ndarray:
        """uint8 (H, W, 3) image of ``camera`` (default size: the workcell camera's)."""
        width = width or self.workcell.camera.width
        height = height or self.workcell.camera.height
        renderer = self._renderer(width, height)
        renderer.update_scene(self.data, camera=camera)
        return renderer.render()

    def _renderer(self, width: int, height: int):
        key = (width, height)
        if key not in self._renderers:
            off = self.model.vis.global_
            if width > off.offwidth or height > off.offheight:
                raise ValueError(
                    f"render size {width}x{height} exceeds the offscreen buffer "
                    f"{off.offwidth}x{off.offheight}"
                )
            try:
                self._renderers[key] = self._mj.Renderer(self.model, height=height, width=width)
            except Exception as error:  # the GL backends raise a variety of errors
                raise RuntimeError(_gl_error_message(error)) from error
        return self._renderers[key]

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()

    def __enter__(self) -> SimScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _unit(v: np.ndarray, fallback) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else np.asarray(fallback, dtype=np.float64)


def _frame_along_x(x: np.ndarray) -> np.ndarray:
    """Rotation whose x column is ``x`` and whose y column is horizontal (z as up as possible)."""
    y = np.cross((0.0, 0.0, 1.0), x)
    if np.linalg.norm(y) < 1e-9:
        y = np.array([0.0, 1.0, 0.0])
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])
