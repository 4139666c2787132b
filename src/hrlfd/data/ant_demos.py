r"""Demonstrations of the Ant tasks: validators, the authors' NumPy importer, and demos from any trajectory.

:func:`register_ant_validators` adds the Ant Maze / Ant Gather checks to :data:`hrlfd.data.demo.ENV_VALIDATORS`
(states of 30 / 50 dims, relative 2-d subgoals, 8-d actions within ±30 when present). The authors' files (the
HRLfD-RbRS paper's, Gao et al., Neural Processing Letters 56:184, 2024) hold the subgoal *after* HIRO's goal
transition (Nachum et al. 2018), :math:`sg_t = h(s_t, g_t, s_{t+1}) = \phi(s_t) + g_t - \phi(s_{t+1})`; the importer
realigns them to the subgoal actually used at step t, :math:`g_t = sg_t + \phi(s_{t+1}) - \phi(s_t)` (exact for
t < T−1, so the last row is dropped).
"""

from __future__ import annotations

import os

import numpy as np
import torch

from hrlfd.data.demo import ENV_VALIDATORS, DemoError, Demonstration, _load_npy, check_continuous_layout
from hrlfd.envs.ant_gather import ANT_GATHER_ENV_ID, ANT_GATHER_OBS_DIM
from hrlfd.envs.ant_maze import ANT_MAZE_ENV_ID, ANT_MAZE_OBS_DIM
from hrlfd.envs.ant_model import CTRL_LIMIT, N_ACTUATORS

ANT_OBS_DIMS = {ANT_MAZE_ENV_ID: ANT_MAZE_OBS_DIM, ANT_GATHER_ENV_ID: ANT_GATHER_OBS_DIM}


def _validate_ant(demo: Demonstration, source: str) -> None:
    """Ant checks: state width of the task, relative 2-d subgoals, (T, 8) float actions within ±30."""
    check_continuous_layout(
        demo,
        source,
        state_dim=ANT_OBS_DIMS[demo.env_id],
        goal_names="x, y",
        action_dim=N_ACTUATORS,
        action_limit=CTRL_LIMIT,
        action_tol=1e-4,
    )


def register_ant_validators() -> None:
    """Add the Ant checks to :data:`~hrlfd.data.demo.ENV_VALIDATORS` (idempotent). Called by the importers here and
    by the Ant recipes before they load a demo; not at import time, so importing this module changes nothing."""
    for env_id in ANT_OBS_DIMS:
        ENV_VALIDATORS.setdefault(env_id, _validate_ant)


def hindsight_subgoals(states: torch.Tensor, k: int, goal_dim: int = 2) -> torch.Tensor:
    r"""Relative subgoals that a trajectory ``states`` (T+1, S) achieved: at a proposal step t = kj the subgoal is
    :math:`\phi(s_{\min(t+k, T)}) - \phi(s_t)`, carried through the segment by h, i.e.
    :math:`g_t = \phi(s_{\mathrm{end}}) - \phi(s_t)` for every t of the segment; returns (T, goal_dim)."""
    n = states.shape[0] - 1
    t = torch.arange(n)
    end = torch.clamp((t // k + 1) * k, max=n)
    phi = states[:, :goal_dim]
    return phi[end] - phi[t]


def demo_from_trajectory(
    states: torch.Tensor,
    actions: torch.Tensor | None,
    env_id: str,
    *,
    k: int = 10,
    metadata: dict | None = None,
) -> Demonstration:
    """A demo ⟨s_t, g_t, a_t⟩ from a recorded trajectory: ``states`` (T+1, S) (s_0 … s_T), ``actions`` (T, 8) or
    None; subgoals by :func:`hindsight_subgoals` (what each k-segment actually reached)."""
    register_ant_validators()
    states = states.detach().float().cpu()
    demo = Demonstration(
        states=states[:-1].contiguous(),
        subgoals=hindsight_subgoals(states, k).float(),
        actions=None if actions is None else actions.detach().float().cpu().contiguous(),
        env_id=env_id,
        subgoal_kind="relative",
        metadata={"source": "trajectory", "steps": int(states.shape[0] - 1), "k": int(k), **(metadata or {})},
    )
    ENV_VALIDATORS[env_id](demo, "trajectory")
    return demo


def import_authors_ant(
    states_path: str | os.PathLike,
    subgoals_path: str | os.PathLike,
    actions_path: str | os.PathLike | None,
    env_id: str = ANT_MAZE_ENV_ID,
    metadata: dict | None = None,
) -> Demonstration:
    """Import the authors' ``Ant{Maze,Gather}_{state,subgoal,action}_demo_*.npy`` (states (T, S), post-transition
    subgoals (T, 2), actions (T, 8) or no file); realigns the subgoals (module docstring) and drops the last row."""
    register_ant_validators()
    if env_id not in ANT_OBS_DIMS:
        raise DemoError(f"unknown Ant env id {env_id!r} (known: {', '.join(ANT_OBS_DIMS)})")
    s = _load_npy(states_path, "states").astype(np.float64)
    sg = _load_npy(subgoals_path, "subgoals").astype(np.float64)
    a = None if actions_path is None else _load_npy(actions_path, "actions").astype(np.float32)
    if s.ndim != 2 or sg.ndim != 2 or sg.shape[1] != 2 or len(sg) != len(s) or len(s) < 2:
        raise DemoError(
            f"authors' Ant demo '{states_path}': need states (T, S) and subgoals (T, 2) with T ≥ 2, "
            f"got {s.shape} and {sg.shape}"
        )
    if a is not None and (a.ndim != 2 or len(a) != len(s)):
        raise DemoError(f"authors' Ant demo '{actions_path}': need actions (T, 8), got {a.shape}")
    g = sg[:-1] + s[1:, :2] - s[:-1, :2]
    demo = Demonstration(
        states=torch.tensor(s[:-1], dtype=torch.float32),
        subgoals=torch.tensor(g, dtype=torch.float32),
        actions=None if a is None else torch.tensor(a[:-1]),
        env_id=env_id,
        subgoal_kind="relative",
        metadata={"source": "authors", "steps": int(len(s) - 1), **(metadata or {})},
    )
    ENV_VALIDATORS[env_id](demo, str(states_path))
    return demo
