"""The 13×17 grid Maze of HRAC / HRLfD-RbRS as a batched TorchRL environment.

Extends :class:`torchrl.envs.EnvBase`: ``B`` grids step at once as tensor ops (``batch_size=()`` works too).

Facts (HRAC ``discrete/env.py``): start S = (11, 1), goal G = (4, 4), 4 actions (up, down, left, right); each action
is replaced by a uniformly random one with probability 0.25; moving into a wall stays and earns 0; otherwise the
reward is ``0.1 · sign(d(s) − d(s'))`` with ``d`` the BFS distance to G, and entering G earns 0.1 and ends the
episode. Episodes are truncated after 200 steps. Since d(S) = 58, an episode's return telescopes to
``0.1 · (58 − d(s_T))``: 5.8 exactly when the goal is reached.
"""

from __future__ import annotations

from collections import deque

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

MAZE_LAYOUT: tuple[str, ...] = (
    "wwwwwwwwwwwwwwwww",
    "w               w",
    "w               w",
    "w  wwwwwwwwwww  w",
    "w  wG        w  w",
    "w  w         w  w",
    "w  wwwwwwww  w  w",
    "w            w  w",
    "w            w  w",
    "wwwwwwwwwwwwww  w",
    "w               w",
    "wS              w",
    "wwwwwwwwwwwwwwwww",
)
MAZE_SHAPE = (13, 17)
MAZE_START = (11, 1)
MAZE_GOAL = (4, 4)
MAZE_ENV_ID = "hrlfd/Maze-v0"
#: (Δrow, Δcol) of the actions 0=up, 1=down, 2=left, 3=right.
ACTION_MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1))


def wall_grid() -> torch.Tensor:
    """Boolean (13, 17) tensor, True on walls."""
    return torch.tensor([[c == "w" for c in row] for row in MAZE_LAYOUT], dtype=torch.bool)


def bfs_distances(target: tuple[int, int] = MAZE_GOAL) -> torch.Tensor:
    """BFS distance of every cell to ``target`` (int64, −1 on walls and unreachable cells)."""
    walls = wall_grid().tolist()
    h, w = MAZE_SHAPE
    dist = [[-1] * w for _ in range(h)]
    dist[target[0]][target[1]] = 0
    queue = deque([target])
    while queue:
        r, c = queue.popleft()
        for dr, dc in ACTION_MOVES:
            nr, nc = r + dr, c + dc
            if not walls[nr][nc] and dist[nr][nc] < 0:
                dist[nr][nc] = dist[r][c] + 1
                queue.append((nr, nc))
    return torch.tensor(dist, dtype=torch.int64)


def free_cell_distances() -> torch.Tensor:
    """(F, F) int64 BFS step distances between the free cells (order of :func:`free_cells`), one BFS per cell."""
    cells = free_cells()
    return torch.stack([bfs_distances((int(r), int(c)))[cells[:, 0], cells[:, 1]] for r, c in cells])


def free_cells() -> torch.Tensor:
    """(126, 2) int64 (row, col) of all free cells, goal included."""
    return (~wall_grid()).nonzero()


class MazeEnv(EnvBase):
    """Batched grid Maze. Observation ``(row, col)`` as float32; action an int64 in {0, 1, 2, 3}.

    Args:
        batch_size: number of grids stepped together (``()`` for one).
        max_steps: truncation horizon (200).
        random_action_prob: probability that an action is replaced by a uniformly random one (0.25).
        pure_exploration: if True the goal does not end the episode (HRAC's adjacency pre-training).
        random_start: if True episodes start in a uniformly drawn free, non-goal cell.
        seed: seed of the env's own generator (the random-action noise and random starts).
    """

    def __init__(
        self,
        batch_size: int | tuple[int, ...] | torch.Size = (),
        *,
        max_steps: int = 200,
        random_action_prob: float = 0.25,
        pure_exploration: bool = False,
        random_start: bool = False,
        seed: int | None = None,
        device: torch.device | str | None = "cpu",
    ) -> None:
        if isinstance(batch_size, int):
            batch_size = (batch_size,)
        super().__init__(batch_size=torch.Size(batch_size), device=device)
        if max_steps < 1:
            raise ValueError(f"max_steps must be ≥ 1, got {max_steps}")
        if not 0.0 <= random_action_prob <= 1.0:
            raise ValueError(f"random_action_prob must lie in [0, 1], got {random_action_prob}")
        self.max_steps = max_steps
        self.random_action_prob = random_action_prob
        self.pure_exploration = pure_exploration
        self.random_start = random_start
        bs = self.batch_size
        dev = self.device
        self._walls = wall_grid().to(dev)
        self._dist = bfs_distances().to(dev)
        self._moves = torch.tensor(ACTION_MOVES, dtype=torch.int64, device=dev)
        self._start = torch.tensor(MAZE_START, dtype=torch.int64, device=dev)
        self._goal = torch.tensor(MAZE_GOAL, dtype=torch.int64, device=dev)
        cells = free_cells().to(dev)
        self._start_cells = cells[(cells != self._goal).any(-1)]
        self._pos = self._start.expand(*bs, 2).clone()
        self._t = torch.zeros(bs, dtype=torch.int64, device=dev)
        self._gen = torch.Generator(device=dev)
        self._gen.manual_seed(0 if seed is None else seed)

        self.observation_spec = Composite(
            observation=Bounded(
                low=torch.zeros(*bs, 2),
                high=torch.tensor([12.0, 16.0]).expand(*bs, 2).clone(),
                shape=(*bs, 2),
                dtype=torch.float32,
                device=dev,
            ),
            shape=bs,
        )
        self.action_spec = Categorical(4, shape=bs, dtype=torch.int64)
        self.reward_spec = Unbounded(shape=(*bs, 1), dtype=torch.float32)
        self.full_done_spec = Composite(
            done=Categorical(2, (*bs, 1), dtype=torch.bool),
            terminated=Categorical(2, (*bs, 1), dtype=torch.bool),
            truncated=Categorical(2, (*bs, 1), dtype=torch.bool),
            shape=bs,
        )

    def set_exploration(self, on: bool) -> None:
        """Switch ``pure_exploration`` and ``random_start`` together (ψ's exploration phase, or the task); the
        next reset starts the episodes accordingly."""
        self.pure_exploration = self.random_start = on

    # ------------------------------------------------------------------ TorchRL hooks
    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        bs = self.batch_size
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict["_reset"].reshape(bs)
        if mask is None:
            mask = torch.ones(bs, dtype=torch.bool, device=self.device)
        if self.random_start:
            idx = torch.randint(len(self._start_cells), bs, generator=self._gen, device=self.device)
            starts = self._start_cells[idx]
        else:
            starts = self._start.expand(*bs, 2)
        self._pos = torch.where(mask.unsqueeze(-1), starts, self._pos)
        self._t = torch.where(mask, torch.zeros_like(self._t), self._t)
        z = torch.zeros(*bs, 1, dtype=torch.bool, device=self.device)
        return TensorDict(
            observation=self._pos.to(torch.float32),
            done=z,
            terminated=z.clone(),
            truncated=z.clone(),
            batch_size=bs,
            device=self.device,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict["action"].reshape(self.batch_size).long()
        u = torch.rand(self.batch_size, generator=self._gen, device=self.device)
        rand_a = torch.randint(4, self.batch_size, generator=self._gen, device=self.device)
        action = torch.where(u < self.random_action_prob, rand_a, action)
        pos, new = self._pos, self._pos + self._moves[action]
        blocked = self._walls[new[..., 0], new[..., 1]]
        new = torch.where(blocked.unsqueeze(-1), pos, new)
        d_old = self._dist[pos[..., 0], pos[..., 1]]
        d_new = self._dist[new[..., 0], new[..., 1]]
        reward = 0.1 * torch.sign(d_old - d_new).to(torch.float32)
        self._pos = new
        self._t = self._t + 1
        at_goal = d_new == 0
        terminated = at_goal & (not self.pure_exploration)
        truncated = (self._t >= self.max_steps) & ~terminated
        return TensorDict(
            observation=new.to(torch.float32),
            reward=reward.unsqueeze(-1),
            done=(terminated | truncated).unsqueeze(-1),
            terminated=terminated.unsqueeze(-1),
            truncated=truncated.unsqueeze(-1),
            batch_size=self.batch_size,
            device=self.device,
        )

    def _set_seed(self, seed: int | None) -> None:
        self._gen.manual_seed(0 if seed is None else int(seed))

    # ------------------------------------------------------------------ helpers
    @property
    def generator(self) -> torch.Generator:
        """The env's own generator (its state belongs in a checkpoint)."""
        return self._gen

    def runtime_state(self) -> dict[str, torch.Tensor]:
        """Positions, step counters and generator state: what a checkpoint needs to continue the episodes."""
        return {"pos": self._pos.clone(), "t": self._t.clone(), "generator": self._gen.get_state()}

    def load_runtime_state(self, state: dict[str, torch.Tensor]) -> None:
        if tuple(state["pos"].shape) != (*self.batch_size, 2):
            raise ValueError(
                f"runtime state of shape {tuple(state['pos'].shape)} for batch {self.batch_size}"
            )
        self._pos = state["pos"].to(self.device).clone()
        self._t = state["t"].to(self.device).clone()
        self._gen.set_state(state["generator"])

    def bfs_distance(self, cells: torch.Tensor) -> torch.Tensor:
        """BFS distance to G of integer (row, col) cells of any leading shape."""
        cells = cells.long()
        return self._dist[cells[..., 0], cells[..., 1]]


def all_pairs_adjacent(k: int) -> torch.Tensor:
    """(126, 126) bool: BFS distance between free cells ``i`` and ``j`` (order of :func:`free_cells`) is ≤ k."""
    dist = free_cell_distances()
    return (dist >= 0) & (dist <= k)


def cell_distance_table() -> torch.Tensor:
    """(H·W, H·W) float step distances between all grid cells (row-major ``r·W + c``), for exact d_st on the Maze.

    Between free cells it is the BFS distance. A wall cell x stands for its nearest free cells N(x) (by Manhattan
    distance o(x)): d(x, y) = o(x) + o(y) + min_{a∈N(x), b∈N(y)} d_BFS(a, b), so a subgoal in a wall costs the
    steps to the free cells around it (and 0 to itself).
    """
    cells = free_cells()
    bfs = free_cell_distances().float()
    h, w = MAZE_SHAPE
    grid = torch.stack(torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij"), -1).reshape(-1, 2)
    manhattan = (grid[:, None, :] - cells[None, :, :]).abs().sum(-1).float()  # (H·W, F)
    offset = manhattan.amin(-1)
    near = manhattan == offset[:, None]
    inf = torch.tensor(float("inf"))
    via = torch.where(near[:, :, None], bfs[None, :, :], inf).amin(1)  # (H·W, F): min over a ∈ N(x)
    table = torch.where(near[None, :, :], via[:, None, :], inf).amin(-1)  # (H·W, H·W): min over b ∈ N(y)
    return (table + offset[:, None] + offset[None, :]).fill_diagonal_(0.0)


_GROUND_TRUTH: dict[int, tuple[torch.Tensor, torch.Tensor]] = {}


@torch.no_grad()
def adjacency_accuracy(anet, k: int, threshold: float, device) -> float:
    """Accuracy of ‖ψ(a) − ψ(b)‖ < threshold against the BFS truth d(a, b) ≤ k over all free-cell pairs."""
    if k not in _GROUND_TRUTH:
        _GROUND_TRUTH[k] = (free_cells().float(), all_pairs_adjacent(k))
    cells, truth = _GROUND_TRUTH[k]
    z = anet(cells.to(device))
    i, j = torch.triu_indices(len(cells), len(cells), offset=1)
    pred = ((z[i] - z[j]).square().sum(-1) + 1e-12).sqrt() < threshold  # ψ's embedding distance
    return (pred.cpu() == truth[i, j]).float().mean().item()
