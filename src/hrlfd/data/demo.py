"""Demonstrations: the one on-disk format, saved validated and loaded validated; the public entry point.

A demonstration (:class:`Demonstration`) is the HRLfD-RbRS paper's (Gao et al., Neural Processing Letters 56:184,
2024) single (suboptimal) trajectory ``D = {⟨s_t, g_t, a_t⟩}``. It is saved as a plain dict of tensors with
:func:`torch.save` and loaded with ``weights_only=True``, so a demo file can never run code.

Every problem with a demo is reported as a :class:`DemoError` whose message is one line naming the file and what is
wrong. This module re-exports the rest of the demo API, which lives in :mod:`~hrlfd.data.demonstration` (the type),
:mod:`~hrlfd.data.demo_validation` (:func:`validate_demo` and the per-env registry :data:`ENV_VALIDATORS`),
:mod:`~hrlfd.data.demo_maze` (Maze facts, the authors' importer) and :mod:`~hrlfd.data.demo_views` (viewers).
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path

import torch

from hrlfd.data.demo_maze import (
    MAZE_MAX_STEPS,
    demo_return,
    import_authors_maze,
    maze_reach_points,
    maze_reached_goal,
    maze_step_rewards,
)
from hrlfd.data.demo_maze import _load_npy as _load_npy  # imported from here by the Ant importer
from hrlfd.data.demo_validation import ENV_VALIDATORS, check_continuous_layout, validate_demo
from hrlfd.data.demo_validation import _first_bad as _first_bad  # imported from here by the Meta-World checks
from hrlfd.data.demo_views import draw_maze_demo, summarize_demo
from hrlfd.data.demonstration import SUBGOAL_KINDS, DemoError, Demonstration, _err

__all__ = [
    "DEMO_FORMAT",
    "DEMO_VERSION",
    "ENV_VALIDATORS",
    "MAZE_MAX_STEPS",
    "SHIPPED_DEMO_DIR",
    "SUBGOAL_KINDS",
    "DemoError",
    "Demonstration",
    "check_continuous_layout",
    "demo_return",
    "draw_maze_demo",
    "import_authors_maze",
    "load_demo",
    "maze_reach_points",
    "maze_reached_goal",
    "maze_step_rewards",
    "save_demo",
    "shipped_demos",
    "summarize_demo",
    "validate_demo",
]

DEMO_FORMAT = "hrlfd-demo"
DEMO_VERSION = 1
#: Folder of the demos shipped with the package (``maze_q3.pt``, ...).
SHIPPED_DEMO_DIR = Path(__file__).parent / "demos"

_FILE_KEYS = ("format", "version", "env_id", "subgoal_kind", "states", "subgoals", "actions", "metadata")


def shipped_demos() -> list[str]:
    """Names of the demos shipped with the package (``load_demo`` accepts them), sorted."""
    return sorted(p.stem for p in SHIPPED_DEMO_DIR.glob("*.pt"))


def save_demo(demo: Demonstration, path: str | os.PathLike) -> Path:
    """Validate ``demo`` and write it atomically to ``path`` in the one hrlfd demo format; return the path.

    The file is :func:`torch.save` of a plain dict ``{"format": "hrlfd-demo", "version": 1, "env_id",
    "subgoal_kind", "states", "subgoals", "actions", "metadata"}``, plus ``"rewards"`` ((T,) float32 r_t, the env
    reward for a_t at s_t) when the demo holds them; a demo without rewards gives the same file as before.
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
    if demo.rewards is not None:
        payload["rewards"] = demo.rewards.detach().cpu().contiguous().clone()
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

    A file without a ``"rewards"`` entry (every file written before they existed) loads with ``rewards=None``.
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
        rewards=raw.get("rewards"),
    )
    validate_demo(demo, src)
    if env_id is not None and demo.env_id != env_id:
        raise DemoError(f"demo '{src}' is for env '{demo.env_id}', expected '{env_id}'")
    return demo
