"""The HIRO/HRAC MuJoCo ant on a floor with static walls, composed as MJCF with ``dm_control.mjcf``.

Builds the MJCF of the ant used by HIRO (Nachum et al. 2018, github.com/tensorflow/models research/efficient-hrl
``environments/assets/ant.xml``) and HRAC (Zhang et al. 2020, github.com/trzhang0116/HRAC ``envs/assets/ant.xml``,
also the ant of the HRLfD-RbRS paper, Gao et al. 2024) element by element with :mod:`dm_control.mjcf`, adds the
static wall boxes of a layout (:mod:`hrlfd.envs.ant_walls`), and compiles it with the modern ``mujoco`` bindings.

The ant (HIRO's ``ant.xml``):

* ``timestep = 0.02``, RK4, ``frame_skip = 5`` ⇒ one env step is ``dt = 0.1`` s of simulated time;
* torso: sphere of radius 0.25 at z = 0.75 on a free joint (armature 0, damping 0); four legs, each a hip capsule
  (0 → (±0.2, ±0.2, 0)), a hinge ``hip_i`` about z in ±30°, a thigh capsule of the same extent, and a hinge
  ``ankle_i`` about (∓1, 1, 0) in 30°…70° (legs 1, 4) or −70°…−30° (legs 2, 3) with a foot capsule to (±0.4, ±0.4, 0);
  capsule radius 0.08;
* joint defaults armature 1, damping 1, limited; geom defaults ``conaffinity = 0`` (the ant's parts touch only the
  floor and walls), condim 3, density 5, friction (1, 0.5, 0.5), margin 0.01, solref (0.02, 1), solimp (0.8, 0.8,
  0.01); inertia from the geoms;
* 8 motors, no gear attribute (gear 1), ``ctrlrange = ±30``, in the order
  ``hip_4, ankle_4, hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3`` (the reference's order: a checkpoint's action
  vector means the same joints here);
* ``qpos`` = torso (x, y, z), quaternion (w, x, y, z), the 8 joint angles (hip_1, ankle_1, …, hip_4, ankle_4): 15;
  ``qvel`` = linear, angular velocity, 8 joint rates: 14. ``qpos0`` puts the torso at (0, 0, 0.75), joints at 0.

A wall is a static box geom with ``contype = conaffinity = 1`` (so the ant collides with it) and the geom defaults
above.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Sequence
from typing import Any, NamedTuple

import mujoco

from hrlfd.envs.ant_walls import WallBox

#: physics step (s) and MuJoCo substeps per env step: dt = 0.1 s.
TIMESTEP = 0.02
FRAME_SKIP = 5
#: torque limit of every motor (gear 1): actions live in [−30, 30]^8.
CTRL_LIMIT = 30.0
N_ACTUATORS = 8
#: qpos[:15] and qvel[:14] are the ant's own coordinates (the only joints in these arenas).
ANT_QPOS_DIM = 15
ANT_QVEL_DIM = 14
TORSO_HEIGHT = 0.75
#: half-size of the (visual) floor plane; a plane collides everywhere, its size only matters for rendering.
FLOOR_HALF_SIZE = 40.0


class _Leg(NamedTuple):
    """One leg of HIRO's ant.xml: body names, its direction in the xy plane, the ankle hinge's axis and range (°)."""

    body: str
    hip_body: str
    thigh_geom: str
    foot_geom: str
    direction: tuple[float, float]
    ankle_axis: tuple[float, float, float]
    ankle_range: tuple[float, float]


_LEGS: tuple[_Leg, ...] = (
    _Leg("front_left_leg", "aux_1", "left_leg_geom", "left_ankle_geom", (1, 1), (-1, 1, 0), (30, 70)),
    _Leg("front_right_leg", "aux_2", "right_leg_geom", "right_ankle_geom", (-1, 1), (1, 1, 0), (-70, -30)),
    _Leg("back_leg", "aux_3", "back_leg_geom", "third_ankle_geom", (-1, -1), (-1, 1, 0), (-70, -30)),
    _Leg("right_back_leg", "aux_4", "rightback_leg_geom", "fourth_ankle_geom", (1, -1), (1, 1, 0), (30, 70)),
)
#: actuated joints in actuator order (HIRO's ant.xml).
ACTUATOR_JOINTS: tuple[str, ...] = tuple(f"{kind}_{k}" for k in (4, 1, 2, 3) for kind in ("hip", "ankle"))


def _mjcf() -> Any:
    """``dm_control.mjcf``, imported on first use: its import drags in a renderer probe that warns without X11."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*DISPLAY environment variable is missing.*")
        from dm_control import mjcf

    return mjcf


def _set_defaults(root: Any) -> None:
    """Compiler, integrator and the joint/geom defaults of the reference ant.xml."""
    root.compiler.angle = "degree"
    root.compiler.inertiafromgeom = "true"
    root.option.timestep = TIMESTEP
    root.option.integrator = "RK4"
    root.default.joint.limited = "true"
    root.default.joint.armature = 1.0
    root.default.joint.damping = 1.0
    g = root.default.geom
    g.conaffinity, g.condim, g.density = 0, 3, 5.0
    g.friction, g.margin = [1.0, 0.5, 0.5], 0.01
    g.solref, g.solimp = [0.02, 1.0], [0.8, 0.8, 0.01]
    g.rgba = [0.8, 0.6, 0.4, 1.0]


def _add_scene(root: Any) -> None:
    """Skybox, checker floor material, the directional light and the floor plane."""
    root.asset.add(
        "texture", type="skybox", builtin="gradient", width=100, height=100, rgb1=[1, 1, 1], rgb2=[0, 0, 0]
    )
    root.asset.add(
        "texture",
        name="texplane",
        type="2d",
        builtin="checker",
        width=100,
        height=100,
        rgb1=[0, 0, 0],
        rgb2=[0.8, 0.8, 0.8],
    )
    plane = root.asset.add(
        "material",
        name="MatPlane",
        texture="texplane",
        shininess=1,
        texrepeat=[60, 60],
        specular=1,
        reflectance=0.5,
    )
    wb = root.worldbody
    wb.add(
        "light",
        directional="true",
        cutoff=100,
        exponent=1,
        diffuse=[1, 1, 1],
        specular=[0.1, 0.1, 0.1],
        pos=[0, 0, 1.3],
        dir=[0, 0, -1.3],
    )
    wb.add(
        "geom",
        name="floor",
        type="plane",
        pos=[0, 0, 0],
        size=[FLOOR_HALF_SIZE, FLOOR_HALF_SIZE, FLOOR_HALF_SIZE],
        conaffinity=1,
        condim=3,
        material=plane,
        rgba=[0.8, 0.9, 0.8, 1],
    )


def _add_leg(torso: Any, k: int, leg: _Leg) -> dict[str, Any]:
    """Leg ``k`` (1-based) under ``torso``: hip capsule, ``hip_k`` hinge, thigh, ``ankle_k`` hinge, foot."""
    sx, sy = leg.direction
    leg_body = torso.add("body", name=leg.body, pos=[0, 0, 0])
    leg_body.add(
        "geom", name=f"aux_{k}_geom", type="capsule", size=[0.08], fromto=[0, 0, 0, 0.2 * sx, 0.2 * sy, 0]
    )
    hip_body = leg_body.add("body", name=leg.hip_body, pos=[0.2 * sx, 0.2 * sy, 0])
    hip = hip_body.add("joint", name=f"hip_{k}", type="hinge", pos=[0, 0, 0], axis=[0, 0, 1], range=[-30, 30])
    hip_body.add(
        "geom", name=leg.thigh_geom, type="capsule", size=[0.08], fromto=[0, 0, 0, 0.2 * sx, 0.2 * sy, 0]
    )
    foot_body = hip_body.add("body", name=f"foot_{k}", pos=[0.2 * sx, 0.2 * sy, 0])
    ankle = foot_body.add(
        "joint",
        name=f"ankle_{k}",
        type="hinge",
        pos=[0, 0, 0],
        axis=list(leg.ankle_axis),
        range=list(leg.ankle_range),
    )
    foot_body.add(
        "geom", name=leg.foot_geom, type="capsule", size=[0.08], fromto=[0, 0, 0, 0.4 * sx, 0.4 * sy, 0]
    )
    return {f"hip_{k}": hip, f"ankle_{k}": ankle}


def _add_ant(root: Any) -> None:
    """The torso on its free joint, the four legs and the 8 motors in :data:`ACTUATOR_JOINTS` order."""
    torso = root.worldbody.add("body", name="torso", pos=[0, 0, TORSO_HEIGHT])
    torso.add("geom", name="torso_geom", type="sphere", size=[0.25], pos=[0, 0, 0])
    torso.add(
        "joint", name="root", type="free", limited="false", pos=[0, 0, 0], margin=0.01, armature=0, damping=0
    )
    joints = {}
    for k, leg in enumerate(_LEGS, start=1):
        joints.update(_add_leg(torso, k, leg))
    for name in ACTUATOR_JOINTS:
        root.actuator.add(
            "motor",
            name=name,
            joint=joints[name],
            ctrllimited="true",
            ctrlrange=[-CTRL_LIMIT, CTRL_LIMIT],
            gear=[1],
        )


def _add_walls(root: Any, walls: Sequence[WallBox]) -> None:
    """One static box geom per wall, colliding with the ant (``contype = conaffinity = 1``)."""
    for w in walls:
        root.worldbody.add(
            "geom",
            name=w.name,
            type="box",
            pos=list(w.pos),
            size=list(w.size),
            contype=1,
            conaffinity=1,
            condim=3,
            rgba=[0.4, 0.4, 0.4, 1],
        )


def build_ant_arena(walls: Sequence[WallBox] = (), model_name: str = "hiro_ant") -> Any:
    """The HIRO ant on a floor with static ``walls``, as a ``dm_control.mjcf.RootElement``.

    See the module docstring for every value; they are the reference ant.xml's, written out here.
    """
    root = _mjcf().RootElement(model=model_name)
    _set_defaults(root)
    _add_scene(root)
    _add_ant(root)
    _add_walls(root, walls)
    return root


@functools.lru_cache(maxsize=16)
def ant_arena_xml(walls: tuple[WallBox, ...] = ()) -> str:
    """The MJCF text of :func:`build_ant_arena` (cached per wall set)."""
    return build_ant_arena(walls).to_xml_string()


def ant_arena_model(walls: Sequence[WallBox] = ()) -> mujoco.MjModel:
    """A freshly compiled ``mujoco.MjModel`` of the ant with ``walls`` (a new model each call, safe to mutate)."""
    return mujoco.MjModel.from_xml_string(ant_arena_xml(tuple(walls)))
