"""Meta-World's facts that configs and demos read (task names, widths, workspace, the object's range), in a module
that imports neither Meta-World nor torch: :mod:`hrlfd.envs.metaworld_env` builds the envs from them."""

from __future__ import annotations

#: Our task names → Meta-World v3 env names.
METAWORLD_TASKS: dict[str, str] = {"door_open": "door-open-v3", "drawer_open": "drawer-open-v3"}
#: Meta-World's horizon (``SawyerXYZEnv.max_path_length``): its own ``TimeLimit`` truncates there.
MAX_PATH_LENGTH = 500
OBS_DIM = 39
ACTION_DIM = 4
#: Observation indices of the hand (end-effector body) position, the achieved goal for hand subgoals.
HAND_SLICE = slice(0, 3)
HAND_INDICES: tuple[int, ...] = (0, 1, 2)
#: Observation indices of the task goal (observable in MT1).
GOAL_SLICE = slice(36, 39)
#: Observation indices of object 1's position (the door's or drawer's handle body), which the variations move.
OBJECT_SLICE = slice(4, 7)
#: Hand workspace per task: Meta-World's mocap box (``hand_low``/``hand_high``), to which every action clips the
#: mocap target; the hand follows the mocap through a weld. Both tasks use (-0.5, 0.40, 0.05)–(0.5, 1.0, 0.5).
HAND_WORKSPACE: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "door_open": ((-0.5, 0.40, 0.05), (0.5, 1.0, 0.5)),
    "drawer_open": ((-0.5, 0.40, 0.05), (0.5, 1.0, 0.5)),
}

#: The box Meta-World's reset draws the object's position from (``obj_low``, ``obj_high`` of the v3 envs): MT1's
#: task variations differ in it, so one demonstration's object can lie that far from another variation's.
OBJECT_RANGE: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "door_open": ((0.0, 0.85, 0.15), (0.1, 0.95, 0.15)),
    "drawer_open": ((-0.1, 0.9, 0.0), (0.1, 0.9, 0.0)),
}

#: Demo env ids: the gymnasium id and the MT1 env name, e.g. ``"Meta-World/MT1/door-open-v3"``.
METAWORLD_DEMO_ENV_IDS: dict[str, str] = {
    task: f"Meta-World/MT1/{name}" for task, name in METAWORLD_TASKS.items()
}
