r"""TD3's target-policy smoothing with the noise on (Fujimoto et al. 2018):

.. math::
    a' = \mathrm{clip}\big(\pi'(s') + \mathrm{clip}(\sigma\epsilon, -c, c),\ a_{lo},\ a_{hi}\big),\quad
    \epsilon \sim \mathcal N(0, I),\qquad y = r + \gamma(1 - d)\min_i Q'_i(s', a').

Pinned against a replayed draw (same seed, one ε per sample and action dimension), in both implementations of
the target: :class:`GoalTD3Loss` (the managers) and :class:`ControllerTD3Loss` (the continuous controller)."""

import pytest
import torch
from tensordict import TensorDict
from torch import nn

from hrlfd.losses.controller_td3 import ControllerTD3Loss
from hrlfd.losses.td3 import GoalTD3Loss
from hrlfd.modules.similarity import SimilarityPotential

N, A = 64, 3
LOW = torch.tensor([-1.0, -2.0, 0.0])
HIGH = torch.tensor([1.0, 0.5, 3.0])
SIGMA, CLIP, GAMMA = 0.7, 0.5, 0.9


class _FirstDims(nn.Module):
    """π(s, …) = s[:A]: the target action is whatever the next observation says (a zero-weight parameter, so
    the actor has parameters to copy)."""

    def __init__(self):
        super().__init__()
        self.w = nn.Parameter(torch.zeros(1))

    def forward(self, s, *rest):
        return s[..., :A] + 0 * self.w


class _LinearQ(nn.Module):
    """Q(s, …, a) = a·w + b."""

    def __init__(self, w, b):
        super().__init__()
        self.w = nn.Parameter(torch.tensor(w))
        self.b = b

    def forward(self, s, *rest):
        return rest[-1] @ self.w[:, None] + self.b


def _critics():
    return [_LinearQ([1.0, -2.0, 0.5], 0.0), _LinearQ([-1.0, 1.0, 1.0], 0.3)]


def _loss(kind, **kw):
    kw = dict(action_low=LOW, action_high=HIGH, gamma=GAMMA, policy_noise=SIGMA, noise_clip=CLIP) | kw
    if kind == "manager":
        return GoalTD3Loss(_FirstDims(), _critics(), input_keys=["observation"], **kw)
    return ControllerTD3Loss(_FirstDims(), _critics(), **kw)


def _batch():
    gen = torch.Generator().manual_seed(11)
    s2 = torch.randn(N, 5, generator=gen)
    s2[:, :A] = LOW + (HIGH - LOW) * torch.rand(N, A, generator=gen)  # π'(s') inside the box …
    s2[:8, :A] = HIGH - 0.05  # … near its top and bottom, so the clamp acts on both sides
    s2[8:16, :A] = LOW + 0.05
    term = torch.rand(N, 1, generator=gen) < 0.3
    return TensorDict(
        {
            "observation": torch.randn(N, 5, generator=gen),
            "subgoal": torch.randn(N, 2, generator=gen),
            "action": torch.randn(N, A, generator=gen),
            ("next", "observation"): s2,
            ("next", "subgoal"): torch.randn(N, 2, generator=gen),
            ("next", "reward"): torch.randn(N, 1, generator=gen),
            ("next", "intrinsic_reward"): torch.randn(N, 1, generator=gen),
            ("next", "terminated"): term,
            ("next", "done"): term,
            ("next", "replan"): torch.zeros(N, 1, dtype=torch.bool),
        },
        batch_size=[N],
    )


def _smoothed_by_hand(pi, eps):
    """clip(π' + clip(σε, ±c), lo, hi), one scalar at a time."""
    out = torch.empty_like(pi)
    for i in range(pi.shape[0]):
        for j in range(pi.shape[1]):
            noise = min(max(SIGMA * float(eps[i, j]), -CLIP), CLIP)
            out[i, j] = min(max(float(pi[i, j]) + noise, float(LOW[j])), float(HIGH[j]))
    return out


def _capture_target_action(loss):
    seen = []
    loss.critics_target[0].register_forward_hook(lambda mod, args, out: seen.append(args[-1].clone()))
    return seen


@pytest.mark.parametrize("kind", ["manager", "controller"])
def test_target_action_and_value_match_a_replayed_draw(kind):
    loss, td = _loss(kind), _batch()
    seen = _capture_target_action(loss)
    reward = td["next", "reward"]
    torch.manual_seed(5)
    y = loss.target_value(td, reward)
    torch.manual_seed(5)
    eps = torch.randn(N, A)
    pi = td["next", "observation"][:, :A]
    a2 = _smoothed_by_hand(pi, eps)
    torch.testing.assert_close(seen[0], a2)
    q1 = a2 @ torch.tensor([1.0, -2.0, 0.5])
    q2 = a2 @ torch.tensor([-1.0, 1.0, 1.0]) + 0.3
    d = td["next", "terminated"].float().squeeze(-1)
    expected = reward.squeeze(-1) + GAMMA * (1 - d) * torch.minimum(q1, q2)
    torch.testing.assert_close(y.squeeze(-1), expected)
    # every branch was taken: noise clipped at ±c, sums clamped at both bounds, and left alone
    noise_clipped = (SIGMA * eps).abs() > CLIP
    assert 0 < noise_clipped.sum() < N * A
    assert (a2 == HIGH).any() and (a2 == LOW).any()
    assert ((a2 > LOW) & (a2 < HIGH) & ~noise_clipped).any()


def test_noise_is_drawn_per_sample_and_dimension_and_never_exceeds_its_clip():
    """σ ≫ c: nearly every noise is ±c, so a' ∈ {π' − c, π' + c} (then clamped); the signs are independent
    across dimensions and samples (one shared draw would make them equal)."""
    loss = _loss("manager", policy_noise=1e4)
    td = _batch()
    td["next", "observation"][:, :A] = torch.tensor([0.0, -1.0, 2.8])  # dim 2: π' + c = 3.3 > a_hi = 3
    seen = _capture_target_action(loss)
    torch.manual_seed(0)
    loss.target_value(td, td["next", "reward"])
    a2 = seen[0]
    up = a2 > td["next", "observation"][:, :A]
    torch.testing.assert_close(a2[up[:, 0], 0], torch.full((int(up[:, 0].sum()),), CLIP))
    torch.testing.assert_close(a2[~up[:, 0], 0], torch.full((int((~up[:, 0]).sum()),), -CLIP))
    assert sorted({round(x, 5) for x in a2[:, 2].tolist()}) == [2.3, 3.0]  # 2.8 − c, and 2.8 + c clamped to 3
    assert 0.25 < up[:, 0].float().mean() < 0.75  # both signs across samples …
    assert 0.25 < (up[:, 0] == up[:, 1]).float().mean() < 0.75  # … and independent across dimensions


def test_zero_clip_or_zero_noise_leaves_the_target_action_alone():
    td = _batch()
    pi = td["next", "observation"][:, :A]
    for kw in ({"noise_clip": 0.0}, {"policy_noise": 0.0}):
        loss = _loss("manager", **kw)
        seen = _capture_target_action(loss)
        loss.target_value(td, td["next", "reward"])
        torch.testing.assert_close(seen[0], torch.maximum(torch.minimum(pi, HIGH), LOW))


def test_a_given_next_action_is_smoothed_too_and_the_shaping_reads_it_unsmoothed():
    """The controller's one target-actor forward a' = π'(s̄', g') serves F^D = γ(1 − d)Φ(s', g', a') − Φ(s, g, a)
    noise-free and the TD target smoothed: y = r + λF^D + γ(1 − d)·min Q'(s', g', clip(a' + clip(σε, ±c)))."""
    gen = torch.Generator().manual_seed(2)
    pot = SimilarityPotential(
        torch.randn(6, 5, generator=gen),
        torch.randn(6, 2, generator=gen),
        torch.randn(6, A, generator=gen),
        sigma_s=2.0,
        sigma_g=2.0,
        sigma_a=0.3,  # narrow on actions: Φ(a') and Φ(a' + noise) differ
    )
    lam = 0.8
    loss, td = _loss("controller", potential=pot, shaping=lam), _batch()
    seen = _capture_target_action(loss)
    torch.manual_seed(9)
    _, meta = loss.value_loss(td)
    torch.manual_seed(9)
    eps = torch.randn(N, A)
    s2, g2 = td["next", "observation"], td["next", "subgoal"]
    pi = s2[:, :A]
    torch.testing.assert_close(seen[0], _smoothed_by_hand(pi, eps))
    d = td["next", "terminated"].float().squeeze(-1)
    phi = pot(td["observation"], td["subgoal"], td["action"])
    f = GAMMA * (1 - d) * pot(s2, g2, pi) - phi
    torch.testing.assert_close(meta["shaping_reward"], (lam * f).mean())
    smoothed_f = GAMMA * (1 - d) * pot(s2, g2, seen[0]) - phi
    assert (lam * smoothed_f.mean() - meta["shaping_reward"]).abs() > 1e-3  # the reading above is not moot
    a2 = seen[0]
    q = torch.minimum(a2 @ torch.tensor([1.0, -2.0, 0.5]), a2 @ torch.tensor([-1.0, 1.0, 1.0]) + 0.3)
    y = td["next", "intrinsic_reward"].squeeze(-1) + lam * f + GAMMA * (1 - d) * q
    torch.testing.assert_close(meta["target_value"], y.mean())
