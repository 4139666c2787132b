r"""A lean TD3 loss (Fujimoto et al. 2018) for goal-conditioned levels.

Extends :class:`torchrl.objectives.LossModule` with the same interface as TorchRL's ``TD3Loss`` (keys through
``set_keys``, separate :meth:`value_loss` and :meth:`actor_loss` returning ``(loss, metadata)``, ``forward``
returning ``loss_*`` entries) but calls plain ``nn.Module`` networks on tensors: no vmap, no functional parameter
swaps, no ``step_mdp``: on small MLPs that machinery costs more than the math it wraps; this one is the bare math
plus key look-ups (timings: ``docs/results/micro_benchmarks.md``).

.. math::
    y = r + \gamma (1 - \mathrm{term}) \min_{i=1,2} Q'_i(s', \mathrm{clip}(\pi'(s') + \mathrm{clip}(\epsilon, \pm c), a_{lo}, a_{hi})),
    \quad L_Q = \sum_i \ell(Q_i(s, a), y), \quad L_\pi = -\overline{Q_1(s, \pi(s))}.

Target networks are deep copies moved by :meth:`update_targets` (Polyak, one fused ``lerp``).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torch import nn
from torch.nn import functional as F
from torchrl.objectives import LossModule


class GoalTD3Loss(LossModule):
    """TD3 with twin critics; ``actor(*inputs)`` and ``critic(*inputs, action)`` take tensors.

    Args:
        actor: maps the tensors at ``input_keys`` to an action.
        critics: two critics mapping (inputs…, action) to Q.
        input_keys: the keys fed to the actor and the critics (e.g. ``["observation"]`` or ``[obs, "subgoal"]``);
            read at the root for s and under ``"next"`` for s'.
        action_low, action_high: bounds of the action (the subgoal box for a manager).
        gamma, policy_noise, noise_clip: TD3 hyper-parameters (noise in absolute action units).
        loss_function: ``"l2"`` or ``"smooth_l1"``.
    """

    @dataclass
    class _AcceptedKeys:
        action: NestedKey = "action"
        reward: NestedKey = "reward"
        done: NestedKey = "done"
        terminated: NestedKey = "terminated"

    default_keys = _AcceptedKeys
    out_keys = ["loss_actor", "loss_qvalue", "pred_value", "target_value"]
    #: Where a prioritized batch holds its importance weights (None: uniform replay, unweighted loss).
    weight_key: NestedKey | None = None

    def __init__(
        self,
        actor: nn.Module,
        critics: Sequence[nn.Module],
        *,
        input_keys: Sequence[NestedKey],
        action_low: torch.Tensor,
        action_high: torch.Tensor,
        gamma: float = 0.99,
        policy_noise: float = 0.2,
        noise_clip: float = 0.5,
        loss_function: str = "smooth_l1",
    ) -> None:
        super().__init__()
        if len(critics) != 2:
            raise ValueError("TD3 needs exactly two critics")
        if not 0 <= gamma <= 1:
            raise ValueError(f"gamma must lie in [0, 1], got {gamma}")
        if loss_function not in ("l2", "smooth_l1"):
            raise ValueError(f"unknown loss_function {loss_function!r}")
        self.actor = actor
        self.critics = nn.ModuleList(critics)
        self.actor_target = copy.deepcopy(actor).requires_grad_(False)
        self.critics_target = copy.deepcopy(self.critics).requires_grad_(False)
        self.input_keys = list(input_keys)
        self.register_buffer("action_low", torch.as_tensor(action_low, dtype=torch.float32))
        self.register_buffer("action_high", torch.as_tensor(action_high, dtype=torch.float32))
        self.gamma, self.policy_noise, self.noise_clip = gamma, policy_noise, noise_clip
        self.distance = F.mse_loss if loss_function == "l2" else F.smooth_l1_loss

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    # the pieces a subclass may reuse
    def inputs(self, tensordict: TensorDictBase, next_: bool = False) -> list[torch.Tensor]:
        src = tensordict.get("next") if next_ else tensordict
        return [src.get(k) for k in self.input_keys]

    def next_inputs(self, tensordict: TensorDictBase) -> list[torch.Tensor]:
        """Inputs at s' (override to transform, e.g. the controller's next subgoal)."""
        return self.inputs(tensordict, next_=True)

    def actor_parameters(self) -> list[nn.Parameter]:
        return list(self.actor.parameters())

    def critic_parameters(self) -> list[nn.Parameter]:
        return list(self.critics.parameters())

    def target_value(
        self, tensordict: TensorDictBase, reward: torch.Tensor, next_action: torch.Tensor | None = None
    ) -> torch.Tensor:
        """y = r + γ(1 − term)·min Q'(s', π'(s') + ε); ``next_action``: π'(s') when the caller has it already."""
        with torch.no_grad():
            nxt = self.next_inputs(tensordict)
            a2 = self.actor_target(*nxt) if next_action is None else next_action
            if self.policy_noise > 0:
                noise = (torch.randn_like(a2) * self.policy_noise).clamp(-self.noise_clip, self.noise_clip)
                a2 = a2 + noise
            a2 = torch.maximum(torch.minimum(a2, self.action_high), self.action_low)
            q2 = torch.minimum(self.critics_target[0](*nxt, a2), self.critics_target[1](*nxt, a2))
            term = tensordict.get(("next", self.tensor_keys.terminated)).to(q2.dtype)
            return reward + self.gamma * (1 - term) * q2

    def value_loss(
        self, tensordict: TensorDictBase, next_action: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, dict]:
        """Σ_i ℓ(Q_i(s, a), y) (see :meth:`critic_loss`); ``next_action``: π'(s') if already computed."""
        reward = tensordict.get(("next", self.tensor_keys.reward)).float()
        y = self.target_value(tensordict, reward, next_action)
        x = self.inputs(tensordict)
        a = tensordict.get(self.tensor_keys.action)
        q1, q2 = self.critics[0](*x, a), self.critics[1](*x, a)
        loss, meta = self.critic_loss(tensordict, q1, q2, y)
        return loss, {"pred_value": q1.detach().mean(), "target_value": y.mean(), **meta}

    def critic_loss(
        self, tensordict: TensorDictBase, q1: torch.Tensor, q2: torch.Tensor, y: torch.Tensor
    ) -> tuple[torch.Tensor, dict]:
        """Σ_i ℓ(Q_i, y), averaged over the batch; with :attr:`weight_key` set (a prioritized replay's
        importance weights w, e.g. ``"priority_weight"``) the w-weighted average, and the per-sample |Q₁ − y|
        returned as ``td_error`` for the buffer's priorities."""
        weight = None if self.weight_key is None else tensordict.get(self.weight_key, None)
        if weight is None:
            return self.distance(q1, y) + self.distance(q2, y), {}
        per_sample = self.distance(q1, y, reduction="none") + self.distance(q2, y, reduction="none")
        loss = (weight.reshape(per_sample.shape) * per_sample).mean()
        return loss, {"td_error": (q1 - y).detach().abs().reshape(-1)}

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        x = self.inputs(tensordict)
        a = self.actor(*x)
        loss, meta = self.actor_objective(tensordict, x, a)
        return loss, meta

    def actor_objective(
        self, tensordict, x: list[torch.Tensor], a: torch.Tensor
    ) -> tuple[torch.Tensor, dict]:
        """−mean Q₁(s, π(s)); the critic is held fixed (its gradients are not accumulated)."""
        critic = self.critics[0]
        with _frozen(critic):
            q = critic(*x, a)
        return -q.mean(), {}

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        loss_q, meta_q = self.value_loss(tensordict)
        loss_a, meta_a = self.actor_loss(tensordict)
        return TensorDict({"loss_qvalue": loss_q, "loss_actor": loss_a, **meta_q, **meta_a})

    @torch.no_grad()
    def update_targets(self, tau: float) -> None:
        """Polyak averaging θ' ← (1 − τ)θ' + τθ on both targets."""
        src = [*self.actor.parameters(), *self.critics.parameters()]
        dst = [*self.actor_target.parameters(), *self.critics_target.parameters()]
        torch._foreach_lerp_(dst, src, tau)


class _frozen:
    """Context manager: no parameter gradients for ``module`` (inputs still get theirs)."""

    def __init__(self, module: nn.Module) -> None:
        self.params = list(module.parameters())

    def __enter__(self):
        self.flags = [p.requires_grad for p in self.params]
        for p in self.params:
            p.requires_grad_(False)

    def __exit__(self, *exc):
        for p, f in zip(self.params, self.flags):
            p.requires_grad_(f)
