"""The manager's pieces no other test reaches: hinges with relative subgoals, TD3's target-policy smoothing, and
HRAC's adjacency-filtered exploration (candidates, threshold, relative targets, fallback)."""

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn

from hrlfd.losses.manager import ManagerLoss
from hrlfd.losses.reachability import ReachabilityTerm
from hrlfd.losses.td3 import GoalTD3Loss
from hrlfd.modules.hierarchical import ManagerStep
from hrlfd.modules.networks import mlp


class _Identity(nn.Module):
    def forward(self, x):
        return x


class _ConstActor(nn.Module):
    """π(s) = a constant (a parameter, so the actor has gradients)."""

    def __init__(self, value):
        super().__init__()
        self.value = nn.Parameter(torch.as_tensor(value, dtype=torch.float32))

    def forward(self, s):
        return self.value.expand(*s.shape[:-1], self.value.numel())


def test_relative_subgoal_hinges_measure_from_phi_s_plus_g():
    """ĝ = φ(s) + g: with ψ = identity the adjacency hinge is [‖g‖ − ε]₊ wherever the agent is, and the
    reachability distance is from φ(s) + g, not from g."""
    g = torch.tensor([3.0, 4.0])  # ‖g‖ = 5
    demo = torch.tensor([[10.0, 10.0]])
    loss = ManagerLoss(
        _ConstActor(g),
        [mlp(4, 1, 8), mlp(4, 1, 8)],
        adjacency_network=_Identity(),
        reachability=ReachabilityTerm(demo, m=1.0, k=1.0, epsilon=1.0),
        eta_adjacency=1.0,
        eta_reachability=1.0,
        epsilon=1.0,
        relative=True,
        input_keys=["observation"],
        action_low=-torch.full((2,), 20.0),
        action_high=torch.full((2,), 20.0),
        policy_noise=0.0,
    )
    s = torch.tensor([[0.0, 0.0], [7.0, 6.0], [-5.0, 2.0]])
    td = TensorDict({"observation": s}, batch_size=[3])
    hinges = loss.subgoal_hinges(td, g.expand(3, 2))
    torch.testing.assert_close(hinges["adjacency_hinge"], torch.full((3,), 4.0))
    expected = (s + g - demo).norm(dim=-1) - 1  # (7, 6) + (3, 4) lands on the demo point
    torch.testing.assert_close(hinges["reachability_hinge"], torch.relu(expected))
    assert hinges["reachability_hinge"][1] == 0 and hinges["reachability_hinge"][0] > 0


class _FirstActionCritic(nn.Module):
    """Q(s, a) = a₀ (and a zero-weight parameter, so it has parameters to copy)."""

    def __init__(self):
        super().__init__()
        self.w = nn.Parameter(torch.zeros(1))

    def forward(self, s, a):
        return a[..., :1] + 0 * self.w


def test_target_policy_smoothing_clips_the_noise_then_the_action():
    torch.manual_seed(0)
    loss = GoalTD3Loss(
        _ConstActor([0.9, 0.0]),
        [_FirstActionCritic(), _FirstActionCritic()],
        input_keys=["observation"],
        action_low=-torch.ones(2),
        action_high=torch.ones(2),
        gamma=1.0,
        policy_noise=10.0,
        noise_clip=0.5,
    )
    n = 4000
    td = TensorDict(
        {
            ("next", "observation"): torch.zeros(n, 2),
            ("next", "terminated"): torch.zeros(n, 1, dtype=torch.bool),
        },
        batch_size=[n],
    )
    y = loss.target_value(td, torch.zeros(n, 1)).squeeze(-1)  # y = a'₀ = clip(0.9 + clip(ε, ±0.5), ±1)
    assert y.min() >= 0.4 - 1e-6 and y.max() <= 1.0
    assert (
        torch.isclose(y, torch.tensor(0.4)).float().mean() > 0.4
    )  # σ = 10 ≫ 0.5: most noise is clipped to −0.5 …
    assert (y == 1.0).float().mean() > 0.45  # … or to +0.5 and then clamped at the bound
    loss.policy_noise = 0.0
    torch.testing.assert_close(loss.target_value(td, torch.zeros(n, 1)), torch.full((n, 1), 0.9))


def _step(relative, noise, n_candidates=20, threshold=1.5):
    manager = TensorDictModule(_ConstActor([2.0, 2.0]), ["observation"], ["action"])
    return ManagerStep(
        manager,
        low=torch.zeros(2),
        high=torch.full((2,), 10.0),
        relative=relative,
        noise_std=noise,
        adjacency=_Identity(),
        n_candidates=n_candidates,
        adjacency_threshold=threshold,
        mode="noisy",
    )


def _td(s):
    n = len(s)
    return TensorDict(
        {"observation": s, "subgoal": torch.zeros(n, 2), "replan": torch.ones(n, 1, dtype=torch.bool)},
        batch_size=[n],
    )


def test_exploration_picks_only_candidates_inside_the_threshold():
    torch.manual_seed(0)
    step = _step(relative=False, noise=1.0)
    s = torch.full((500, 2), 2.0)
    g = step.propose(_td(s))
    dist = (g - s).norm(dim=-1)
    assert (dist < 1.5).all()  # each picked candidate is adjacent to φ(s) in ψ-space …
    assert (g != 2.0).any(-1).float().mean() > 0.95  # … and is a noisy one, not the noise-free goal
    assert g.std(0).min() > 0.3


def test_exploration_measures_relative_candidates_from_the_agent():
    """Relative: the candidate's target is φ(s) + g. g ≈ (2, 2) is 2.8 from the agent, beyond the threshold 1.5,
    so a pick is a candidate the noise pulled to ‖g‖ < 1.5, or the noise-free (2, 2) when none was; read as
    absolute targets the same candidates lie ≈ 8 from an agent at (8, 8), so all of them fall back."""
    torch.manual_seed(0)
    s = torch.full((500, 2), 8.0)
    g = _step(relative=True, noise=1.0).propose(_td(s))
    fallback = (g == 2.0).all(-1)
    assert (g[~fallback].norm(dim=-1) < 1.5).all()
    assert fallback.float().mean() < 0.5
    absolute = _step(relative=False, noise=1.0).propose(_td(s))
    assert (absolute == 2.0).all()


def test_exploration_falls_back_to_the_noise_free_goal_when_no_candidate_qualifies():
    torch.manual_seed(0)
    step = _step(relative=False, noise=0.5, threshold=0.1)  # the agent at (8, 8), every candidate near (2, 2)
    g = step.propose(_td(torch.full((50, 2), 8.0)))
    torch.testing.assert_close(g, torch.full((50, 2), 2.0))
    step.set_mode("deterministic")
    torch.testing.assert_close(step.propose(_td(torch.full((3, 2), 2.0))), torch.full((3, 2), 2.0))
