"""The HIRO/HRAC MuJoCo ant and its arenas (U-maze blocks, gather walls), composed with ``dm_control.mjcf``.

Builds the MJCF of the ant used by HIRO (efficient-hrl ``environments/assets/ant.xml``) and HRAC/RbRS
(``envs/assets/ant.xml``) element by element with :mod:`dm_control.mjcf`, adds static wall boxes from a layout, and
compiles it with the modern ``mujoco`` bindings. Also holds what the single (gymnasium) and batched (TorchRL) envs
share, so that both step the same physics from the same random draws: the reset-noise draw, the torso yaw, the gather
sensor model and :class:`AntArenaEnv`, a :class:`gymnasium.Env` base that owns one ``MjModel``/``MjData`` pair.

The ant (HIRO facts, algorithm.md §5.4):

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

Reset (HIRO ``ant.py`` reset_model): ``qpos = qpos0 + U(−0.1, 0.1)^15``, ``qvel = qvel0 + 0.1·N(0, 1)^14`` (the
quaternion is perturbed too and left unnormalised, as in the reference; MuJoCo normalises it when integrating).

Arenas: a wall is a static box geom with ``contype = conaffinity = 1`` (so the ant collides with it) and the geom
defaults above. The U-maze (HIRO ``maze_env.py``, ``'Maze'``) puts the centre of cell (i, j) at
``(j·s − x_r, i·s − y_r)`` with ``s`` the size scaling and ``(x_r, y_r) = (j_r·s, i_r·s)`` the robot cell, so the ant
starts at the origin; a wall cell is a box of half-sizes ``(s/2, s/2, h·s/2)`` centred at height ``h·s/2``. The
gather arena (HRAC ``gather_env.py``) has four walls at distance ``r + 1`` from the origin (``r`` the activity range,
10), half-sizes ``(r + 1.5, 0.5, 1)``, centred at z = 0.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from collections.abc import Sequence
from typing import Any, ClassVar, NamedTuple

import gymnasium
import mujoco
import numpy as np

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
#: reset noise: qpos + U(−0.1, 0.1), qvel + 0.1·N(0, 1).
RESET_QPOS_NOISE = 0.1
RESET_QVEL_NOISE = 0.1
#: half-size of the (visual) floor plane; a plane collides everywhere, its size only matters for rendering.
FLOOR_HALF_SIZE = 40.0

#: HIRO's ``'Maze'`` structure (row 0 is the row of smallest y; ``'r'`` is the robot's start cell, free).
U_MAZE: tuple[tuple[int | str, ...], ...] = (
    (1, 1, 1, 1, 1),
    (1, "r", 0, 0, 1),
    (1, 1, 1, 0, 1),
    (1, 0, 0, 0, 1),
    (1, 1, 1, 1, 1),
)
MAZE_SIZE_SCALING = 8.0
MAZE_HEIGHT = 0.5
#: gather: objects on the even grid of [−r, r), walls at ±(r + 1).
GATHER_ACTIVITY_RANGE = 10.0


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


@dataclasses.dataclass(frozen=True)
class WallBox:
    """A static box wall: centre ``pos`` and half-sizes ``size`` (MuJoCo's box convention), both (x, y, z)."""

    name: str
    pos: tuple[float, float, float]
    size: tuple[float, float, float]

    def contains_xy(self, xy: Sequence[float], margin: float = 0.0) -> bool:
        """Whether the point ``xy`` lies in the wall's footprint grown by ``margin`` on every side."""
        return all(abs(float(xy[k]) - self.pos[k]) <= self.size[k] + margin for k in range(2))


def _robot_cell(structure: Sequence[Sequence[int | str]]) -> tuple[int, int]:
    for i, row in enumerate(structure):
        for j, c in enumerate(row):
            if c == "r":
                return i, j
    raise ValueError("maze structure has no robot cell 'r'")


def maze_cell_center(
    i: int, j: int, structure: Sequence[Sequence[int | str]] = U_MAZE, scaling: float = MAZE_SIZE_SCALING
) -> tuple[float, float]:
    """World (x, y) of the centre of cell (row i, column j): ``(j·s − j_r·s, i·s − i_r·s)``, robot cell at 0."""
    ri, rj = _robot_cell(structure)
    return (j - rj) * scaling, (i - ri) * scaling


def maze_walls(
    structure: Sequence[Sequence[int | str]] = U_MAZE,
    scaling: float = MAZE_SIZE_SCALING,
    height: float = MAZE_HEIGHT,
) -> tuple[WallBox, ...]:
    """One box per wall cell (value 1) of ``structure``: half-sizes ``(s/2, s/2, h·s/2)`` at ``z = h·s/2``.

    For the U-maze (s = 8, h = 0.5) these are 8×8×4 blocks; the free cells are centred at (0,0), (8,0), (16,0),
    (16,8), (16,16), (8,16), (0,16), i.e. the free area is [−4, 20]² minus the block x ∈ [−4, 12], y ∈ [4, 12].
    """
    walls = []
    for i, row in enumerate(structure):
        for j, c in enumerate(row):
            if c == 1:
                x, y = maze_cell_center(i, j, structure, scaling)
                walls.append(
                    WallBox(
                        f"block_{i}_{j}",
                        (x, y, height / 2 * scaling),
                        (0.5 * scaling, 0.5 * scaling, height / 2 * scaling),
                    )
                )
            elif c not in (0, "r"):
                raise ValueError(
                    f"unsupported maze cell {c!r} at ({i}, {j}); only 0, 1 and 'r' are static cells"
                )
    return tuple(walls)


def gather_walls(activity_range: float = GATHER_ACTIVITY_RANGE) -> tuple[WallBox, ...]:
    """The four gather walls at ``±(r + 1)``, half-sizes ``(r + 1.5, 0.5, 1)`` (HRAC: ±11, 11.5 × 0.5 × 1)."""
    d = activity_range + 1.0
    long = d + 0.5
    return (
        WallBox("wall1", (0.0, -d, 0.0), (long, 0.5, 1.0)),
        WallBox("wall2", (0.0, d, 0.0), (long, 0.5, 1.0)),
        WallBox("wall3", (-d, 0.0, 0.0), (0.5, long, 1.0)),
        WallBox("wall4", (d, 0.0, 0.0), (0.5, long, 1.0)),
    )


def _mjcf() -> Any:
    """``dm_control.mjcf``, imported on first use: its import drags in a renderer probe that warns without X11."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*DISPLAY environment variable is missing.*")
        from dm_control import mjcf

    return mjcf


def build_ant_arena(walls: Sequence[WallBox] = (), model_name: str = "hiro_ant") -> Any:
    """The HIRO ant on a floor with static ``walls``, as a ``dm_control.mjcf.RootElement``.

    See the module docstring for every value; they are the reference ant.xml's, written out here.
    """
    mjcf = _mjcf()
    root = mjcf.RootElement(model=model_name)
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

    torso = wb.add("body", name="torso", pos=[0, 0, TORSO_HEIGHT])
    torso.add("geom", name="torso_geom", type="sphere", size=[0.25], pos=[0, 0, 0])
    torso.add(
        "joint", name="root", type="free", limited="false", pos=[0, 0, 0], margin=0.01, armature=0, damping=0
    )
    joints = {}
    for k, (leg, aux, thigh, foot, (sx, sy), ankle_axis, ankle_range) in enumerate(_LEGS, start=1):
        leg_body = torso.add("body", name=leg, pos=[0, 0, 0])
        leg_body.add(
            "geom", name=f"aux_{k}_geom", type="capsule", size=[0.08], fromto=[0, 0, 0, 0.2 * sx, 0.2 * sy, 0]
        )
        hip_body = leg_body.add("body", name=aux, pos=[0.2 * sx, 0.2 * sy, 0])
        joints[f"hip_{k}"] = hip_body.add(
            "joint", name=f"hip_{k}", type="hinge", pos=[0, 0, 0], axis=[0, 0, 1], range=[-30, 30]
        )
        hip_body.add("geom", name=thigh, type="capsule", size=[0.08], fromto=[0, 0, 0, 0.2 * sx, 0.2 * sy, 0])
        foot_body = hip_body.add("body", name=f"foot_{k}", pos=[0.2 * sx, 0.2 * sy, 0])
        joints[f"ankle_{k}"] = foot_body.add(
            "joint",
            name=f"ankle_{k}",
            type="hinge",
            pos=[0, 0, 0],
            axis=list(ankle_axis),
            range=list(ankle_range),
        )
        foot_body.add("geom", name=foot, type="capsule", size=[0.08], fromto=[0, 0, 0, 0.4 * sx, 0.4 * sy, 0])
    for name in ACTUATOR_JOINTS:
        root.actuator.add(
            "motor",
            name=name,
            joint=joints[name],
            ctrllimited="true",
            ctrlrange=[-CTRL_LIMIT, CTRL_LIMIT],
            gear=[1],
        )

    for w in walls:
        wb.add(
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
    return root


@functools.lru_cache(maxsize=16)
def ant_arena_xml(walls: tuple[WallBox, ...] = ()) -> str:
    """The MJCF text of :func:`build_ant_arena` (cached per wall set)."""
    return build_ant_arena(walls).to_xml_string()


def ant_arena_model(walls: Sequence[WallBox] = ()) -> mujoco.MjModel:
    """A freshly compiled ``mujoco.MjModel`` of the ant with ``walls`` (a new model each call, safe to mutate)."""
    return mujoco.MjModel.from_xml_string(ant_arena_xml(tuple(walls)))


def sample_reset_state(
    rng: np.random.Generator, qpos0: np.ndarray, qvel0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """HIRO's reset noise: ``qpos0 + U(−0.1, 0.1)^nq`` then ``qvel0 + 0.1·N(0, 1)^nv``, drawn in that order."""
    qpos = qpos0 + rng.uniform(low=-RESET_QPOS_NOISE, high=RESET_QPOS_NOISE, size=qpos0.shape[-1])
    qvel = qvel0 + rng.standard_normal(qvel0.shape[-1]) * RESET_QVEL_NOISE
    return qpos, qvel


def torso_yaw(quat: np.ndarray) -> np.ndarray:
    """Heading of the torso's x axis in the world xy plane, from the quaternion (w, x, y, z), shape (..., 4).

    HIRO's ``get_ori``: rotate the unit vector (1, 0, 0) by q (``q v q⁻¹``) and take ``atan2`` of its (x, y) part,
    ``atan2(2(xy + wz), w² + x² − y² − z²)`` (for a unit quaternion the denominator is ``1 − 2(y² + z²)``; the
    reference uses the conjugate, not the inverse, so an unnormalised q scales both parts alike and the angle is the
    same).
    """
    w, x, y, z = (quat[..., k] for k in range(4))
    return np.arctan2(2.0 * (x * y + w * z), w * w + x * x - y * y - z * z)


def gather_sensor_readings(
    robot_xy: np.ndarray,
    yaw: np.ndarray,
    obj_xy: np.ndarray,
    obj_is_apple: np.ndarray,
    obj_alive: np.ndarray,
    n_bins: int = 10,
    sensor_range: float = 6.0,
    sensor_span: float = 2 * math.pi,
) -> tuple[np.ndarray, np.ndarray]:
    """Range-sensor bins of the gather task (rllab/HRAC ``get_readings``), batched over leading dims.

    For an object at distance ``d ≤ range`` and bearing ``θ = atan2(Δy, Δx) − yaw`` wrapped to (−π, π] and inside the
    span (``|θ| ≤ span/2``), the bin is ``⌊(θ + span/2) / (span / n_bins)⌋`` (bin 0 starts right behind the ant, at
    θ = −π, and bins run counter-clockwise) and the reading is ``1 − d / range``; where several objects of a kind
    share a bin the nearest one wins (the reference writes far → near). Shapes: ``robot_xy`` (..., 2), ``yaw`` (...),
    ``obj_xy`` (..., K, 2), ``obj_is_apple``/``obj_alive`` (..., K) bool. Returns apple and bomb readings (..., n_bins).

    θ = π exactly would index bin ``n_bins`` (an IndexError in the reference, a measure-zero event); it is put in the
    last bin.
    """
    delta = obj_xy - robot_xy[..., None, :]
    dist = np.sqrt(delta[..., 0] ** 2 + delta[..., 1] ** 2)
    angle = np.arctan2(delta[..., 1], delta[..., 0]) - yaw[..., None]
    angle = np.mod(angle, 2 * math.pi)
    angle = np.where(angle > math.pi, angle - 2 * math.pi, angle)
    half_span = 0.5 * sensor_span
    seen = obj_alive & (dist <= sensor_range) & (np.abs(angle) <= half_span)
    bins = np.clip(((angle + half_span) / (sensor_span / n_bins)).astype(np.int64), 0, n_bins - 1)
    intensity = np.where(seen, 1.0 - dist / sensor_range, 0.0)
    # nearest object per bin = largest intensity; one-hot over bins then max over objects.
    onehot = bins[..., None] == np.arange(n_bins)
    per_bin = np.where(onehot, intensity[..., None], 0.0)
    apples = np.where(obj_is_apple[..., None], per_bin, 0.0).max(axis=-2, initial=0.0)
    bombs = np.where(obj_is_apple[..., None], 0.0, per_bin).max(axis=-2, initial=0.0)
    return apples, bombs


def sample_gather_objects(
    rng: np.random.Generator,
    n_apples: int = 8,
    n_bombs: int = 8,
    activity_range: float = GATHER_ACTIVITY_RANGE,
    robot_object_spacing: float = 2.0,
) -> tuple[np.ndarray, np.ndarray]:
    """HRAC's object layout: apples then bombs at distinct points ``2·(k_x, k_y)``, ``k ∈ {−r/2, …, r/2 − 1}``.

    Each coordinate is drawn as ``2·integers(−r/2, r/2)`` (x then y) and redrawn while the point is closer than
    ``robot_object_spacing`` to the origin (``x² + y² < 4`` excludes (0, 0) only) or already taken. Returns
    ``xy`` (n, 2) float64 and ``is_apple`` (n,) bool, apples first.
    """
    lo, hi = int(-activity_range / 2), int(activity_range / 2)
    taken: set[tuple[int, int]] = set()
    points: list[tuple[int, int]] = []
    for count in (n_apples, n_apples + n_bombs):
        while len(points) < count:
            x = int(rng.integers(lo, hi)) * 2
            y = int(rng.integers(lo, hi)) * 2
            if x * x + y * y < robot_object_spacing**2 or (x, y) in taken:
                continue
            points.append((x, y))
            taken.add((x, y))
    is_apple = np.zeros(len(points), dtype=bool)
    is_apple[:n_apples] = True
    return np.asarray(points, dtype=np.float64).reshape(-1, 2), is_apple


class AntArenaEnv(gymnasium.Env):
    """Base :class:`gymnasium.Env` for the ant tasks: one ``MjModel``/``MjData``, HIRO's reset noise and stepping.

    Extends ``gymnasium.Env`` directly rather than ``gymnasium.envs.mujoco.MujocoEnv`` (which insists on an XML file
    on disk and adds ``mj_rnePostConstraint`` to every step); the physics calls are the same:
    reset = ``mj_resetData`` + noisy ``qpos``/``qvel`` + ``mj_forward``; step = ``ctrl ← a`` then ``mj_step`` × 5.
    MuJoCo clamps ``ctrl`` to ±30 itself. Subclasses define the spaces, ``_task_reset`` and ``step``.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": round(1 / (TIMESTEP * FRAME_SKIP)),
    }

    def __init__(
        self, walls: Sequence[WallBox], render_mode: str | None = None, width: int = 480, height: int = 480
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.walls = tuple(walls)
        self.model = ant_arena_model(self.walls)
        self.data = mujoco.MjData(self.model)
        self.init_qpos = self.data.qpos.copy()
        self.init_qvel = self.data.qvel.copy()
        self.frame_skip = FRAME_SKIP
        self.dt = TIMESTEP * FRAME_SKIP
        self.torso_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "torso")
        self.action_space = gymnasium.spaces.Box(-CTRL_LIMIT, CTRL_LIMIT, (N_ACTUATORS,), np.float32)
        self.render_mode = render_mode
        self._render_size = (height, width)
        self._renderer: mujoco.Renderer | None = None
        self.t = 0

    # ---- physics ----------------------------------------------------------------------------------------------
    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Write ``qpos``/``qvel`` and recompute the derived quantities (``mj_forward``), as gymnasium does."""
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)

    def _reset_ant(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        qpos, qvel = sample_reset_state(self.np_random, self.init_qpos, self.init_qvel)
        self.set_state(qpos, qvel)

    def _simulate(self, action: np.ndarray) -> None:
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (N_ACTUATORS,):
            raise ValueError(f"action must have shape ({N_ACTUATORS},), got {action.shape}")
        self.data.ctrl[:] = action
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)

    def ant_observation(self) -> np.ndarray:
        """The ant's 29 coordinates: ``qpos[:15]`` then ``qvel[:14]`` (float64)."""
        return np.concatenate([self.data.qpos[:ANT_QPOS_DIM], self.data.qvel[:ANT_QVEL_DIM]])

    @property
    def torso_xy(self) -> np.ndarray:
        """Torso position (x, y) as ``qpos[:2]``."""
        return self.data.qpos[:2].copy()

    # ---- rendering -----------------------------------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """Top-down ``rgb_array`` frame (the reference viewer: camera distance 50, elevation −90), or None."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, *self._render_size)
            self._camera = mujoco.MjvCamera()
            self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
            xs = [w.pos[0] for w in self.walls] or [0.0]
            ys = [w.pos[1] for w in self.walls] or [0.0]
            self._camera.lookat[:] = [(min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2, 0.0]
            self._camera.distance, self._camera.elevation, self._camera.azimuth = 50.0, -90.0, 90.0
        self._renderer.update_scene(self.data, self._camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
