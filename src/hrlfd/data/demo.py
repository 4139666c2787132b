"""Demonstrations: one in-memory type, one on-disk format, validation on load, an importer and two viewers.

A demonstration is the paper's single (suboptimal) trajectory ``D = {⟨s_t, g_t, a_t⟩}``: the state before each
action, the subgoal actually used at that step and the action taken (optional). It is saved as a plain dict of
tensors with :func:`torch.save` and loaded with ``weights_only=True``, so a demo file can never run code.

Every problem with a demo is reported as a :class:`DemoError` whose message is one line naming the file and what is
wrong. Per-environment checks (state inside the maze, action range, ...) live in :data:`ENV_VALIDATORS`, a registry
keyed by env id that other tasks extend.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict

from hrlfd.envs.maze import MAZE_ENV_ID, MAZE_GOAL, MAZE_SHAPE, MAZE_START, bfs_distances, wall_grid

DEMO_FORMAT = "hrlfd-demo"
DEMO_VERSION = 1
SUBGOAL_KINDS = ("absolute", "relative")
#: Folder of the demos shipped with the package (``maze_q3.pt``, ...).
SHIPPED_DEMO_DIR = Path(__file__).parent / "demos"
#: The Maze's truncation horizon: a shorter Maze episode ended by entering the goal.
MAZE_MAX_STEPS = 200

_FILE_KEYS = ("format", "version", "env_id", "subgoal_kind", "states", "subgoals", "actions", "metadata")


class DemoError(ValueError):
    """A demonstration that cannot be used; the message is one line naming the demo and the problem."""


@dataclass
class Demonstration:
    """One demonstration ``D = {⟨s_t, g_t, a_t⟩}_{t<T}``.

    Attributes:
        states: (T, S) float32, the state s_t before each action (Maze: (row, col)).
        subgoals: (T, G) float32, the subgoal g_t actually used at step t.
        actions: (T,) int64 (discrete) or (T, A) float32 (continuous) actions a_t; None for a state/subgoal demo.
        env_id: id of the task the demo was recorded in (e.g. ``"hrlfd/Maze-v0"``).
        subgoal_kind: ``"absolute"`` (g is a target φ-point) or ``"relative"`` (target is φ(s) + g).
        metadata: plain-Python facts about the demo (quality, return, steps, reached_goal, source, ...).
    """

    states: torch.Tensor
    subgoals: torch.Tensor
    actions: torch.Tensor | None
    env_id: str
    subgoal_kind: str = "absolute"
    metadata: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        """Number of steps T."""
        return int(self.states.shape[0])

    def absolute_subgoals(self) -> torch.Tensor:
        """(T, G) subgoal targets in φ-space: φ(s_t) + g_t for relative subgoals (φ(s) = s[:, :G]), else g_t."""
        if self.subgoal_kind == "relative":
            return self.states[:, : self.subgoals.shape[-1]] + self.subgoals
        return self.subgoals

    def to_tensordict(self) -> TensorDict:
        """The demo as a TensorDict of batch [T] with keys ``observation``, ``subgoal`` and ``action``."""
        data: dict[str, torch.Tensor] = {"observation": self.states, "subgoal": self.subgoals}
        if self.actions is not None:
            data["action"] = self.actions
        return TensorDict(data, batch_size=[len(self)])


# ---------------------------------------------------------------------------------------------------- validation
def _err(source: str, problem: str) -> DemoError:
    """A DemoError ``demo '<source>': <problem>`` squeezed onto one line."""
    return DemoError(" ".join(f"demo '{source}': {problem}".split()))


def _first_bad(mask: torch.Tensor) -> int:
    """Row index of the first True entry of a (T, ...) mask (caller checks mask.any())."""
    rows = mask.reshape(mask.shape[0], -1).any(-1)
    return int(rows.nonzero()[0, 0])


def check_continuous_layout(
    demo: Demonstration,
    source: str,
    *,
    state_dim: int,
    goal_names: str,
    action_dim: int,
    action_limit: float,
    action_tol: float,
) -> None:
    """The checks every continuous task's validator shares: ``state_dim``-wide states, relative subgoals with one
    dim per name in ``goal_names`` (e.g. ``"x, y"``), and — if the demo has actions — float32 ``(T, action_dim)``
    actions within ±``action_limit`` (+``action_tol``)."""
    env_id = demo.env_id
    if demo.states.shape[1] != state_dim:
        raise _err(source, f"states must have {state_dim} dims for '{env_id}', got {demo.states.shape[1]}")
    goal_dim = len(goal_names.split(","))
    if demo.subgoals.shape[1] != goal_dim:
        raise _err(
            source,
            f"subgoals must have {goal_dim} dims ({goal_names}) for '{env_id}', got {demo.subgoals.shape[1]}",
        )
    if demo.subgoal_kind != "relative":
        raise _err(source, f"subgoals must be relative for '{env_id}', got {demo.subgoal_kind!r}")
    a = demo.actions
    if a is not None:
        if a.dtype != torch.float32 or a.dim() != 2 or a.shape[1] != action_dim:
            raise _err(source, f"actions must be float32 (T, {action_dim}), got {a.dtype} {tuple(a.shape)}")
        out = a.abs() > action_limit + action_tol
        if out.any():
            raise _err(source, f"action at step {_first_bad(out)} is outside ±{action_limit:g}")


def _check_finite(name: str, x: torch.Tensor, source: str) -> None:
    if x.is_floating_point():
        nan = torch.isnan(x)
        if nan.any():
            raise _err(source, f"{name} contain NaN (first at step {_first_bad(nan)})")
        inf = torch.isinf(x)
        if inf.any():
            raise _err(source, f"{name} contain inf (first at step {_first_bad(inf)})")


def _check_plain(value: Any, where: str, source: str) -> None:
    """Metadata must be plain Python (loadable with ``weights_only=True``)."""
    if value is None or type(value) in (bool, int, float, str):  # exact: np.float64 subclasses float
        return
    if type(value) in (list, tuple):
        for i, v in enumerate(value):
            _check_plain(v, f"{where}[{i}]", source)
        return
    if type(value) is dict:
        for k, v in value.items():
            if type(k) is not str:
                raise _err(source, f"metadata key {k!r} in {where} is not a str")
            _check_plain(v, f"{where}[{k!r}]", source)
        return
    raise _err(
        source, f"metadata {where} has type {type(value).__name__}; only plain Python values are allowed"
    )


def _validate_maze(demo: Demonstration, source: str) -> None:
    """Maze checks: (row, col) integral states inside the 13×17 grid and off walls; 2-d subgoals; actions 0..3."""
    if demo.states.shape[1] != 2:
        raise _err(
            source, f"states must have 2 dims (row, col) for '{MAZE_ENV_ID}', got {demo.states.shape[1]}"
        )
    if demo.subgoals.shape[1] != 2:
        raise _err(source, f"subgoals must have 2 dims for '{MAZE_ENV_ID}', got {demo.subgoals.shape[1]}")
    s = demo.states
    frac = s != torch.round(s)
    if frac.any():
        t = _first_bad(frac)
        raise _err(source, f"state {tuple(s[t].tolist())} at step {t} is not an integer (row, col) cell")
    cells = s.long()
    rows, cols = MAZE_SHAPE
    outside = (cells[:, 0] < 0) | (cells[:, 0] >= rows) | (cells[:, 1] < 0) | (cells[:, 1] >= cols)
    if outside.any():
        t = _first_bad(outside)
        raise _err(source, f"state {tuple(cells[t].tolist())} at step {t} is outside the {rows}×{cols} grid")
    on_wall = wall_grid()[cells[:, 0], cells[:, 1]]
    if on_wall.any():
        t = _first_bad(on_wall)
        raise _err(source, f"state {tuple(cells[t].tolist())} at step {t} is inside a wall")
    a = demo.actions
    if a is not None:
        if a.dtype != torch.int64 or a.dim() != 1:
            raise _err(
                source,
                f"actions must be int64 of shape (T,) for '{MAZE_ENV_ID}', got {a.dtype} {tuple(a.shape)}",
            )
        bad = (a < 0) | (a > 3)
        if bad.any():
            t = _first_bad(bad)
            raise _err(source, f"action {int(a[t])} at step {t} is out of range (expected 0..3)")


#: Per-environment demo checks, keyed by env id. A validator takes (demo, source) and raises DemoError.
ENV_VALIDATORS: dict[str, Callable[[Demonstration, str], None]] = {MAZE_ENV_ID: _validate_maze}


def validate_demo(demo: Demonstration, source: str = "demo") -> None:
    """Raise :class:`DemoError` (one line naming ``source``) unless ``demo`` is a well-formed demo of a known env.

    Generic checks: tensor types and dtypes, (T, S) states and (T, G) subgoals, T ≥ 1, equal lengths, finite
    values, a valid subgoal kind, plain metadata; then the env's own checks from :data:`ENV_VALIDATORS`.
    """
    if not isinstance(demo, Demonstration):
        raise _err(source, f"expected a Demonstration, got {type(demo).__name__}")
    if not isinstance(demo.env_id, str):
        raise _err(source, f"env_id must be a str, got {type(demo.env_id).__name__}")
    if demo.subgoal_kind not in SUBGOAL_KINDS:
        raise _err(source, f"subgoal_kind must be one of {SUBGOAL_KINDS}, got {demo.subgoal_kind!r}")
    for name in ("states", "subgoals"):
        x = getattr(demo, name)
        if not isinstance(x, torch.Tensor):
            raise _err(source, f"{name} must be a torch.Tensor, got {type(x).__name__}")
        if x.dtype != torch.float32:
            raise _err(source, f"{name} must be float32, got {x.dtype}")
        if x.dim() != 2:
            raise _err(source, f"{name} must have shape (T, D), got {tuple(x.shape)}")
    a = demo.actions
    if a is not None:
        if not isinstance(a, torch.Tensor):
            raise _err(source, f"actions must be a torch.Tensor or None, got {type(a).__name__}")
        if not ((a.dtype == torch.int64 and a.dim() == 1) or (a.dtype == torch.float32 and a.dim() == 2)):
            raise _err(
                source,
                f"actions must be int64 (T,) or float32 (T, A), got {a.dtype} of shape {tuple(a.shape)}",
            )
    lengths = {"states": demo.states.shape[0], "subgoals": demo.subgoals.shape[0]}
    if a is not None:
        lengths["actions"] = a.shape[0]
    if len(set(lengths.values())) > 1:
        listed = ", ".join(f"{k} {v}" for k, v in lengths.items())
        raise _err(source, f"length mismatch between states, subgoals and actions ({listed} steps)")
    if lengths["states"] == 0:
        raise _err(source, "is empty (0 steps)")
    if demo.subgoal_kind == "relative" and demo.subgoals.shape[1] > demo.states.shape[1]:
        raise _err(source, "relative subgoals have more dims than the states")
    _check_finite("states", demo.states, source)
    _check_finite("subgoals", demo.subgoals, source)
    if a is not None:
        _check_finite("actions", a, source)
    if not isinstance(demo.metadata, dict):
        raise _err(source, f"metadata must be a dict, got {type(demo.metadata).__name__}")
    _check_plain(demo.metadata, "metadata", source)
    validator = ENV_VALIDATORS.get(demo.env_id)
    if validator is None:
        known = ", ".join(repr(k) for k in sorted(ENV_VALIDATORS))
        raise _err(source, f"unknown env_id {demo.env_id!r} (known: {known})")
    validator(demo, source)


# ---------------------------------------------------------------------------------------------------- file format
def shipped_demos() -> list[str]:
    """Names of the demos shipped with the package (``load_demo`` accepts them), sorted."""
    return sorted(p.stem for p in SHIPPED_DEMO_DIR.glob("*.pt"))


def save_demo(demo: Demonstration, path: str | os.PathLike) -> Path:
    """Validate ``demo`` and write it atomically to ``path`` in the one hrlfd demo format; return the path.

    The file is :func:`torch.save` of a plain dict ``{"format": "hrlfd-demo", "version": 1, "env_id",
    "subgoal_kind", "states", "subgoals", "actions", "metadata"}``.
    """
    path = Path(path)
    validate_demo(demo, str(path))
    payload = {
        "format": DEMO_FORMAT,
        "version": DEMO_VERSION,
        "env_id": demo.env_id,
        "subgoal_kind": demo.subgoal_kind,
        "states": demo.states.detach().cpu().contiguous().clone(),
        "subgoals": demo.subgoals.detach().cpu().contiguous().clone(),
        "actions": None if demo.actions is None else demo.actions.detach().cpu().contiguous().clone(),
        "metadata": dict(demo.metadata),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "xb") as f:
            torch.save(payload, f)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _resolve(name_or_path: str | os.PathLike) -> Path:
    if isinstance(name_or_path, str) and name_or_path in shipped_demos():
        return SHIPPED_DEMO_DIR / f"{name_or_path}.pt"
    path = Path(name_or_path)
    try:
        is_file = path.is_file()
    except (OSError, ValueError):  # e.g. an embedded NUL byte or a name too long for the OS
        is_file = False
    if not is_file:
        shipped = ", ".join(shipped_demos()) or "none"
        raise DemoError(f"demo file '{path}' not found (shipped demos: {shipped})")
    return path


def load_demo(name_or_path: str | os.PathLike, env_id: str | None = None) -> Demonstration:
    """Load and validate a demo: a shipped name (see :func:`shipped_demos`) or a file path.

    Raises :class:`DemoError` if the file is missing or unreadable, is not an hrlfd demo, fails
    :func:`validate_demo`, or (when ``env_id`` is given) belongs to another env.
    """
    path = _resolve(name_or_path)
    src = str(path)
    try:
        raw = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        first = (str(e).strip().splitlines() or [""])[0][:200]
        raise _err(src, f"cannot be read as a torch file ({type(e).__name__}: {first})") from None
    if not isinstance(raw, dict) or raw.get("format") != DEMO_FORMAT:
        raise _err(src, f"is not an hrlfd demo file (expected a dict with format {DEMO_FORMAT!r})")
    if raw.get("version") != DEMO_VERSION:
        raise _err(
            src, f"has unsupported demo format version {raw.get('version')!r} (expected {DEMO_VERSION})"
        )
    missing = [k for k in _FILE_KEYS if k not in raw]
    if missing:
        raise _err(src, f"is missing the entries {missing}")
    demo = Demonstration(
        states=raw["states"],
        subgoals=raw["subgoals"],
        actions=raw["actions"],
        env_id=raw["env_id"],
        subgoal_kind=raw["subgoal_kind"],
        metadata=raw["metadata"],
    )
    validate_demo(demo, src)
    if env_id is not None and demo.env_id != env_id:
        raise DemoError(f"demo '{src}' is for env '{demo.env_id}', expected '{env_id}'")
    return demo


# ---------------------------------------------------------------------------------------------------- Maze facts
def _maze_cells(demo: Demonstration) -> torch.Tensor:
    return demo.states.round().long()


def maze_reached_goal(demo: Demonstration) -> bool:
    """Whether a Maze demo ends by entering the goal: ``metadata["reached_goal"]`` if recorded, else inferred
    (the episode stopped before the 200-step limit with its last state next to G)."""
    recorded = demo.metadata.get("reached_goal")
    if isinstance(recorded, bool):
        return recorded
    last = _maze_cells(demo)[-1]
    return len(demo) < MAZE_MAX_STEPS and int(bfs_distances()[last[0], last[1]]) == 1


def maze_reach_points(demo: Demonstration, append_goal: bool = True) -> torch.Tensor:
    """The demo's goal-space states φ(s^D_j) for the reachability term, in time order. A demo that does not reach
    the goal gets G appended as its last point when ``append_goal`` (paper §5.1: "if there are only incomplete
    demonstrations, we could add the state of goal at the end")."""
    points = demo.states[:, :2].float()
    if append_goal and not maze_reached_goal(demo):
        points = torch.cat([points, torch.tensor([MAZE_GOAL], dtype=torch.float32)])
    return points


def demo_return(demo: Demonstration) -> float | None:
    """The env return recomputed from the states, where the env allows it (else None).

    Maze: ``0.1 · (d(s_0) − d(s_end))`` with d the BFS distance to G and s_end = G if the demo reaches the goal,
    else its last state (the state after the last action is not stored, so a time-out is exact to ±0.1).
    """
    if demo.env_id != MAZE_ENV_ID:
        return None
    dist = bfs_distances()
    cells = _maze_cells(demo)
    d0 = int(dist[cells[0, 0], cells[0, 1]])
    d_end = 0 if maze_reached_goal(demo) else int(dist[cells[-1, 0], cells[-1, 1]])
    return round(0.1 * (d0 - d_end), 6)


# ---------------------------------------------------------------------------------------------------- importer
def _load_npy(path: str | os.PathLike, what: str) -> np.ndarray:
    p = Path(path)
    if not p.is_file():
        raise DemoError(f"authors' {what} file '{p}' not found")
    try:
        return np.load(p, allow_pickle=False)
    except Exception as e:
        raise DemoError(
            f"authors' {what} file '{p}' is not a readable .npy array ({type(e).__name__})"
        ) from None


def import_authors_maze(
    states_path: str | os.PathLike, actions_path: str | os.PathLike, subgoals_path: str | os.PathLike
) -> Demonstration:
    """Import one of the authors' three-file NumPy Maze demos (``Maze_{state,action,subgoal}_demo_*.npy``).

    Expected: states (T, 2) integer (row, col) before each action; actions (T,) integer 0=up, 1=down, 2=left,
    3=right; subgoals (T, 1, 2) (or (T, 2)) float absolute (row, col). Metadata: source="authors", steps, the
    recomputed return and reached_goal.
    """
    states = _load_npy(states_path, "states")
    actions = _load_npy(actions_path, "actions")
    subgoals = _load_npy(subgoals_path, "subgoals")
    if states.ndim != 2 or states.shape[1] != 2:
        raise DemoError(f"authors' states file '{states_path}' must have shape (T, 2), got {states.shape}")
    if not np.issubdtype(states.dtype, np.integer):
        raise DemoError(
            f"authors' states file '{states_path}' must hold integers (int64), got {states.dtype}"
        )
    if actions.ndim != 1:
        raise DemoError(f"authors' actions file '{actions_path}' must have shape (T,), got {actions.shape}")
    if not np.issubdtype(actions.dtype, np.integer):
        raise DemoError(
            f"authors' actions file '{actions_path}' must hold integers (int64), got {actions.dtype}"
        )
    if subgoals.ndim == 3 and subgoals.shape[1:] == (1, 2):
        subgoals = subgoals[:, 0]
    if subgoals.ndim != 2 or subgoals.shape[1] != 2:
        raise DemoError(
            f"authors' subgoals file '{subgoals_path}' must have shape (T, 1, 2) or (T, 2), got {subgoals.shape}"
        )
    if not np.issubdtype(subgoals.dtype, np.floating):
        raise DemoError(
            f"authors' subgoals file '{subgoals_path}' must hold floats (float32), got {subgoals.dtype}"
        )
    demo = Demonstration(
        states=torch.as_tensor(states.astype(np.float32)),
        subgoals=torch.as_tensor(subgoals.astype(np.float32)),
        actions=torch.as_tensor(actions.astype(np.int64)),
        env_id=MAZE_ENV_ID,
        subgoal_kind="absolute",
        metadata={"source": "authors", "files": [str(states_path), str(actions_path), str(subgoals_path)]},
    )
    validate_demo(demo, str(states_path))
    reached = maze_reached_goal(demo)
    demo.metadata.update(steps=len(demo), reached_goal=reached)
    demo.metadata["return"] = demo_return(demo)
    return demo


# ---------------------------------------------------------------------------------------------------- viewers
def summarize_demo(demo: Demonstration) -> str:
    """A few human-readable lines: env, length, subgoal kind, actions, (recomputed) return, goal reach, metadata."""
    if demo.actions is None:
        acts = "no actions"
    elif demo.actions.dtype == torch.int64:
        acts = "discrete actions"
    else:
        acts = f"continuous actions (dim {demo.actions.shape[1]})"
    lines = [
        f"env: {demo.env_id}",
        f"length: {len(demo)} steps; {demo.subgoal_kind} subgoals (dim {demo.subgoals.shape[1]}); {acts}",
    ]
    ret = demo_return(demo)
    if ret is not None:
        reached = maze_reached_goal(demo)
        start, end = tuple(_maze_cells(demo)[0].tolist()), tuple(_maze_cells(demo)[-1].tolist())
        recorded = demo.metadata.get("return")
        how = "recomputed from the states" + (f"; recorded {recorded}" if recorded is not None else "")
        lines.append(f"return: {ret:.2f} ({how}); reaches goal: {'yes' if reached else 'no'}")
        lines.append(f"path: {start} -> {end}")
        if not reached:
            lines.append(
                f"incomplete: the goal {MAZE_GOAL} is appended to its states for the reachability term "
                "(demo_append_goal=true, the default; false keeps the states as they are)"
            )
    elif "return" in demo.metadata:
        lines.append(f"return: {demo.metadata['return']} (recorded)")
    if demo.metadata:
        meta = ", ".join(f"{k}={v}" for k, v in demo.metadata.items())
        lines.append(f"metadata: {meta}")
    return "\n".join(lines)


def draw_maze_demo(demo: Demonstration, path: str | os.PathLike) -> Path:
    """Write a PNG of a Maze demo: walls, start S, goal G, the states as a path coloured by time, subgoals as x."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if demo.env_id != MAZE_ENV_ID:
        raise DemoError(f"draw_maze_demo needs a '{MAZE_ENV_ID}' demo, got '{demo.env_id}'")
    path = Path(path)
    fig = Figure(figsize=(6.4, 5.2), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.imshow(wall_grid().numpy(), cmap="Greys", vmin=0, vmax=1.3, origin="upper")
    s = demo.states.numpy()
    t = np.arange(len(s))
    ax.plot(s[:, 1], s[:, 0], "-", color="0.6", lw=1, zorder=1)
    dots = ax.scatter(s[:, 1], s[:, 0], c=t, cmap="viridis", s=14, zorder=2)
    g = demo.absolute_subgoals().numpy()
    ax.scatter(g[:, 1], g[:, 0], marker="x", c="tab:red", s=30, zorder=3, label="subgoals")
    ax.scatter([MAZE_START[1]], [MAZE_START[0]], marker="s", c="tab:blue", s=80, zorder=4, label="start")
    ax.scatter(
        [MAZE_GOAL[1]], [MAZE_GOAL[0]], marker="*", c="gold", edgecolors="k", s=200, zorder=4, label="goal"
    )
    fig.colorbar(dots, ax=ax, label="step")
    ret = demo.metadata.get("return")
    if type(ret) not in (int, float):
        ret = demo_return(demo)
    ax.set_title(f"{demo.env_id}: {len(demo)} steps, return {ret:.2f}")
    ax.legend(loc="lower right", fontsize=7)
    ax.set_xticks(range(MAZE_SHAPE[1]))
    ax.set_yticks(range(MAZE_SHAPE[0]))
    ax.tick_params(labelsize=6)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path
