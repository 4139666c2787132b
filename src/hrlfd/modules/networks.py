"""Networks of HRAC (``hrac/models.py``, ``discrete/model.py``), built from TorchRL's ``MLP``."""

from __future__ import annotations

import torch
from torch import nn
from torchrl.modules import MLP


def mlp(
    in_features: int, out_features: int, hidden: int = 300, depth: int = 2, layer_norm: bool = False
) -> MLP:
    """``Linear(in, h)–ReLU–…–Linear(h, out)`` with ``depth`` hidden layers (TorchRL ``MLP`` concatenates inputs).

    ``layer_norm``: ``Linear–LayerNorm–ReLU`` hidden layers (TorchRL's ``norm_class``), which bounds what a critic
    can extrapolate and keeps off-policy TD from diverging (Ball et al. 2023, RLPD; Gallici et al. 2024, PQN).
    """
    norm = {"norm_class": nn.LayerNorm, "norm_kwargs": {"normalized_shape": hidden}} if layer_norm else {}
    return MLP(
        in_features=in_features,
        out_features=out_features,
        num_cells=[hidden] * depth,
        activation_class=nn.ReLU,
        **norm,
    )


class ScaledSquash(nn.Module):
    """``low + (high − low)·sigmoid(x)`` (absolute goals) or ``scale·tanh(x)`` (relative goals).

    HRAC's manager heads: the Maze manager outputs absolute (row, col) subgoals in ``[0, 13]×[0, 17]`` through a
    sigmoid; the Ant manager outputs relative subgoals in ``±10`` through a tanh.
    """

    def __init__(self, net: nn.Module, low: torch.Tensor, high: torch.Tensor, kind: str = "sigmoid") -> None:
        super().__init__()
        if kind not in ("sigmoid", "tanh"):
            raise ValueError(f"unknown squash {kind!r}")
        self.net, self.kind = net, kind
        self.register_buffer("low", torch.as_tensor(low, dtype=torch.float32))
        self.register_buffer("high", torch.as_tensor(high, dtype=torch.float32))

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        x = self.net(*inputs)
        if self.kind == "sigmoid":
            return self.low + (self.high - self.low) * torch.sigmoid(x)
        return (self.low + self.high) / 2 + (self.high - self.low) / 2 * torch.tanh(x)


class AdjacencyNetwork(nn.Module):
    r"""HRAC's ANet ψ: goal space → embedding, :math:`\tilde d_{st}(a, b) \approx (k/\varepsilon_k)\lVert\psi(a)-\psi(b)\rVert`.

    ``Linear(2,128)–ReLU–Linear(128,128)–ReLU–Linear(128,128)–ReLU–Linear(128,32)``.
    """

    def __init__(self, goal_dim: int = 2, hidden: int = 128, embedding: int = 32) -> None:
        super().__init__()
        self.net = MLP(
            in_features=goal_dim, out_features=embedding, num_cells=[hidden] * 3, activation_class=nn.ReLU
        )

    def forward(self, goal: torch.Tensor) -> torch.Tensor:
        return self.net(goal)


class ScaledInput(nn.Module):
    r"""``net(…, x_f/σ, …, x_{f+n−1}/σ, rest…)``: the ``n_scaled`` inputs from index ``first`` (default 0) divided
    by σ; with ``goal_offset`` the second input g becomes g − φ(x₁) first.

    A representation option on top of HRAC's raw-coordinate networks: σ keeps coordinates near unit scale, and the
    goal offset lets the controller see where its absolute subgoal lies relative to itself. With ``first=1`` it
    scales only the subgoal of ``(s, g[, a])``: Meta-World's hand subgoals are ≤ 5 cm, so g in metres reaches the
    first layer as numbers ~0.01 beside a 39-d state of order 0.1–1, and g/σ ∈ [−1, 1] is what the networks see.
    """

    def __init__(
        self,
        net: nn.Module,
        scale: torch.Tensor | float,
        n_scaled: int,
        *,
        goal_offset: bool = False,
        first: int = 0,
    ) -> None:
        super().__init__()
        if goal_offset and (n_scaled < 2 or first != 0):
            raise ValueError("goal_offset needs the (observation, subgoal) inputs to be scaled")
        self.net, self.n_scaled, self.goal_offset, self.first = net, n_scaled, goal_offset, first
        self.register_buffer("scale", torch.as_tensor(scale, dtype=torch.float32))

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        xs = list(inputs)
        if self.goal_offset:
            xs[1] = xs[1] - xs[0][..., : xs[1].shape[-1]]
        lo, hi = self.first, self.first + self.n_scaled
        xs[lo:hi] = [x.float() / self.scale for x in xs[lo:hi]]
        return self.net(*xs)
