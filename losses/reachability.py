r"""HRLfD-RbRS's reachability term: the manager's subgoals kept within m steps of the demonstration (paper §4.1).

The constrained objective :math:`\max_{\theta_h}\mathbb E[\sum_t \gamma^t r^h_{kt}]` s.t.
:math:`d_{st}(s^D_{kt}, \phi^{-1}(g_{kt})) < m` is relaxed by reward shaping into

.. math::
    \max_{\theta_h}\ \mathbb E\Big[\sum_t \gamma^t \big(r^h_{kt} - \eta_1\,H(d_{kt}, m)\big)\Big],\qquad
    d_{kt} = \min_{j \in \mathcal T_{kt}} d_{st}(s^D_j, \hat g_{kt}),\qquad H(x, c) = [x/c - 1]_+,

with ĝ the subgoal in goal space. What this module leaves open is read three ways, each a switch:

* the demo states :math:`\mathcal T_{kt}` the min runs over (``demo_set``): ``all`` of them; ``time``, those whose
  index j lies within ``window`` of the segment's start time kt (the paper's time-indexed constraint); ``ahead``,
  those from the one nearest φ(s_kt) to ``window`` indices after it (direction along the demo without a time lock:
  an agent ahead of the demo is not pulled back); with a ``lead`` L > 0 (ours) the window starts L indices past
  the nearest one, :math:`\mathcal T_{kt} = \{\min(j^* + L, T - 1), \dots, j^* + L + W\}`, so a subgoal at
  the agent's own place, more than m steps from the demo L steps on, is penalized: the term then pulls the
  manager along the demo where its critic does not tell subgoals apart;
* the shortest-transition distance d_st (``distance``): ``psi``, the adjacency network's estimate
  :math:`\tilde d_{st}(a, b) = (k/\varepsilon_k)\lVert\psi(a) - \psi(b)\rVert` (HRAC), or ``table``, an exact
  distance between grid cells (BFS on the Maze, :func:`hrlfd.envs.maze.cell_distance_table`). A subgoal in a
  cell the controller can never reach (``unreachable``, the Maze's walls) has no finite hitting time: it counts as
  ``unreachable_distance`` steps from every demo state, farther than any reachable cell. With ``interpolate`` the
  per-sample distance field min_j d(·, s^D_j) over the grid cells is read bilinearly at ĝ, so it has a gradient
  in the subgoal and can act on the actor's proposal (ours: the paper gives no differentiable exact d_st);
* where it acts (in :class:`hrlfd.losses.ManagerLoss`): on the actor's proposal (differentiable through ψ) or
  subtracted from the stored transition's reward r^h, so the critic carries it to earlier decisions;
* the radius of each demo point (``radius``): m for every one (the paper), or a radius m_j per point, the hinge
  then being :math:`\min_{j\in\mathcal T} [d_{st}(s^D_j, \hat g)/m_j - 1]_+` (ours: a goal appended to an
  incomplete demo can get half the demo's gap to it, so the subgoals on the way there are not penalized).

Everything is one distance matrix between the batch and the demo rows and a masked min: no loop over either.
"""

from __future__ import annotations

import torch
from torch import nn

DEMO_SETS = ("all", "time", "ahead")
DISTANCES = ("psi", "table")


class ReachabilityTerm(nn.Module):
    """Per-sample :math:`H(\\min_{j\\in\\mathcal T} d_{st}(s^D_j, \\hat g), m)` against a fixed demonstration.

    Args:
        demo_goals: (T, d) goal-space points φ(s^D_j) of the demonstration, in time order (a goal appended to an
            incomplete demo is its last row).
        m: the reachability radius in steps; k: the manager's interval; epsilon: ε_k, the embedding radius of k
            steps (``psi`` only).
        demo_set: ``all`` | ``time`` | ``ahead``; window: the half-width (``time``) or length (``ahead``) of the
            index window, in demo steps; lead: for ``ahead``, how many demo steps past the nearest one the window
            starts (0: at it).
        distance: ``psi`` | ``table``; cell_table: for ``table``, the (H·W, H·W) distance between grid cells
            (row-major), goal-space points being rounded and clamped to the (H, W) grid ``grid_shape``;
            unreachable: for ``table``, an (H·W,) bool mask of the cells no subgoal can reach; they count as
            ``unreachable_distance`` steps (default: 1 + the largest finite distance of the table); interpolate:
            for ``table``, read the distance field bilinearly at the subgoal (differentiable) instead of at its cell.
        radius: (T,) per-point radii m_j (default: m for every point).
    """

    def __init__(
        self,
        demo_goals: torch.Tensor,
        *,
        m: float,
        k: float,
        epsilon: float = 1.1,
        demo_set: str = "all",
        window: int = 20,
        lead: int = 0,
        distance: str = "psi",
        cell_table: torch.Tensor | None = None,
        grid_shape: tuple[int, int] | None = None,
        unreachable: torch.Tensor | None = None,
        unreachable_distance: float | None = None,
        interpolate: bool = False,
        radius: torch.Tensor | None = None,
    ) -> None:
        super().__init__()
        if demo_set not in DEMO_SETS:
            raise ValueError(f"unknown demo_set {demo_set!r}; expected one of {', '.join(DEMO_SETS)}")
        if distance not in DISTANCES:
            raise ValueError(f"unknown distance {distance!r}; expected one of {', '.join(DISTANCES)}")
        if m <= 0 or k <= 0 or epsilon <= 0:
            raise ValueError(f"m, k and epsilon must be > 0, got {m}, {k}, {epsilon}")
        if window < 0 or lead < 0:
            raise ValueError(f"window and lead must be ≥ 0, got {window}, {lead}")
        if distance == "table" and (cell_table is None or grid_shape is None):
            raise ValueError("distance='table' needs cell_table and grid_shape")
        if demo_goals.ndim != 2 or len(demo_goals) == 0:
            raise ValueError(
                f"demo_goals must be a non-empty (T, d) tensor, got shape {tuple(demo_goals.shape)}"
            )
        if radius is not None and (radius.shape != (len(demo_goals),) or not bool((radius > 0).all())):
            raise ValueError(
                f"radius must hold one value > 0 per demo point ({len(demo_goals)}), got {radius.tolist()}"
            )
        self.m, self.k, self.epsilon = float(m), float(k), float(epsilon)
        self.register_buffer("radius", None if radius is None else radius.float())
        self.demo_set, self.window, self.lead, self.distance = demo_set, int(window), int(lead), distance
        self.grid_shape = grid_shape
        self.register_buffer("demo_goals", demo_goals.float())
        self.register_buffer("cell_table", None if cell_table is None else cell_table.float())
        self.register_buffer("unreachable", unreachable)
        if unreachable is not None and unreachable_distance is None:
            unreachable_distance = float(cell_table[~unreachable][:, ~unreachable].max()) + 1.0
        self.unreachable_distance = unreachable_distance
        self.interpolate = bool(interpolate) and distance == "table"
        to_demo = None
        if self.interpolate:  # d(x, s^D_j) for every grid cell x and demo state: fixed, so computed once
            to_demo = self.cell_table[:, self._cells(self.demo_goals)]
            if unreachable is not None:
                far = torch.full_like(to_demo, unreachable_distance)
                to_demo = torch.where(unreachable[:, None], far, to_demo)
        self.register_buffer("cell_to_demo", to_demo)
        self._psi_demo: torch.Tensor | None = None
        self._psi_demo_key: tuple | None = None

    @property
    def differentiable(self) -> bool:
        """True when the hinge has a gradient in the subgoal: ψ distances, or an interpolated table (a table read
        at the subgoal's cell is a step function)."""
        return self.distance == "psi" or self.interpolate

    def _field_at(self, field: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """Bilinear reading of per-sample grid fields (N, H·W) at continuous points (N, 2); cells sit at integer
        (row, col)."""
        h, w = self.grid_shape
        r = points[:, 0].clamp(0, h - 1)
        c = points[:, 1].clamp(0, w - 1)
        r0 = r.detach().floor().clamp(0, h - 2)
        c0 = c.detach().floor().clamp(0, w - 2)
        fr, fc = (r - r0).unsqueeze(-1), (c - c0).unsqueeze(-1)
        base = (r0 * w + c0).long().unsqueeze(-1)
        corners = field.gather(-1, torch.cat([base, base + 1, base + w, base + w + 1], -1))  # (N, 4)
        top = corners[:, :1] * (1 - fc) + corners[:, 1:2] * fc
        bottom = corners[:, 2:3] * (1 - fc) + corners[:, 3:4] * fc
        return (top * (1 - fr) + bottom * fr).squeeze(-1)

    def _cells(self, points: torch.Tensor) -> torch.Tensor:
        h, w = self.grid_shape
        cells = points.detach().round().long()
        r, c = cells[..., 0].clamp(0, h - 1), cells[..., 1].clamp(0, w - 1)
        return r * w + c

    def distances(
        self, points: torch.Tensor, psi: nn.Module | None, psi_points: torch.Tensor | None = None
    ) -> torch.Tensor:
        """(N, T) estimated step distances d_st(points_i, s^D_j); ``psi_points`` = ψ(points) if already computed."""
        if self.distance == "table":
            cells = self._cells(points)
            d = self.cell_table[cells][:, self._cells(self.demo_goals)]
            if self.unreachable is None:
                return d
            return torch.where(
                self.unreachable[cells][:, None], torch.full_like(d, self.unreachable_distance), d
            )
        return (self.k / self.epsilon) * torch.cdist(
            psi(points) if psi_points is None else psi_points, self.psi_demo(psi)
        )

    def psi_demo(self, psi: nn.Module) -> torch.Tensor:
        """ψ(s^D_j) for every demo state, without gradient, recomputed only when ψ or the demo changed: between
        two of ψ's training rounds every manager update reads the same embeddings. The cache is keyed on each
        tensor's storage and in-place version counter (an optimizer step, ``load_state_dict`` and ``.to()``
        all change one of them), so it never serves a stale value."""
        tensors = [*psi.parameters(), *psi.buffers(), self.demo_goals]
        key = (id(psi), tuple((t.data_ptr(), t._version) for t in tensors))
        if key != self._psi_demo_key:
            with torch.no_grad():
                self._psi_demo = psi(self.demo_goals)
            self._psi_demo_key = key
        return self._psi_demo

    def demo_mask(self, here_dist: torch.Tensor | None, t: torch.Tensor | None, n: int) -> torch.Tensor:
        """(N, T) bool: the demo indices each sample's min runs over."""
        T = len(self.demo_goals)
        j = torch.arange(T, device=self.demo_goals.device)
        if self.demo_set == "all":
            return torch.ones(n, T, dtype=torch.bool, device=j.device)
        if self.demo_set == "time":
            if t is None:
                raise ValueError("demo_set='time' needs the segments' start times")
            centre = t.reshape(-1, 1).long().clamp(0, T - 1)
            return (j - centre).abs() <= self.window
        nearest = here_dist.argmin(-1, keepdim=True)  # j*(s): the demo state nearest φ(s)
        start = (nearest + self.lead).clamp(max=T - 1)
        return (j >= start) & (j <= nearest + self.lead + self.window)

    def forward(
        self,
        here: torch.Tensor,
        target: torch.Tensor,
        psi: nn.Module | None = None,
        t: torch.Tensor | None = None,
        psi_target: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Per-sample H for goal-space positions ``here`` = φ(s) and subgoals ``target`` = ĝ, both (N, d);
        ``t``: (N,) or (N, 1) segment start times (``time`` only); ``psi_target`` = ψ(ĝ) if already computed.
        Differentiable in ``target`` for ``psi``."""
        here_dist = None
        if self.demo_set == "ahead":
            with torch.no_grad():
                here_dist = self.distances(here, psi)
        mask = self.demo_mask(here_dist, t, len(target))
        if self.interpolate:  # the field min_{j∈𝒯} d(x, s^D_j) (/ m_j) over all cells x, read at ĝ
            to_demo = self.cell_to_demo  # (H·W, T)
            if self.radius is not None:
                to_demo = to_demo / self.radius
            inf = torch.full((), float("inf"), device=to_demo.device)
            field = torch.where(mask[:, None, :], to_demo[None], inf).amin(-1)  # (N, H·W)
            nearest = self._field_at(field, target)
        else:
            d = self.distances(target, psi, psi_target)
            if self.radius is not None:
                d = d / self.radius
            nearest = torch.where(mask, d, torch.full_like(d, float("inf"))).amin(-1)
        if self.radius is not None:  # already in units of each point's radius
            return torch.relu(nearest - 1.0)
        return torch.relu(nearest / self.m - 1.0)


__all__ = ["DEMO_SETS", "DISTANCES", "ReachabilityTerm"]
