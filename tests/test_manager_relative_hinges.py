r"""The manager's hinges with relative subgoals (Ant, Meta-World): every term reads ĝ = φ(s) + g, φ(s) = s[:d].

.. math::
    \mathrm{adj} = [\lVert\psi(\phi(s)) - \psi(\hat g)\rVert - \varepsilon]_+,\qquad
    H = [\min_{j\in\mathcal T}(k/\varepsilon)\lVert\psi(\hat g) - \psi(s^D_j)\rVert / m - 1]_+,

in the actor's loss (differentiable in g), in the critic's reward (reward form, the stored g), and in the
``ahead`` reading, whose window starts at the demo state nearest φ(s), not ĝ. The observations are wider than
the goal space, so reading the wrong entries fails too."""

import math

import torch
from tensordict import TensorDict
from torch import nn

from hrlfd.losses.manager import ManagerLoss
from hrlfd.losses.reachability import ReachabilityTerm

D, OBS, N = 2, 5, 6
EPS, C = 1.5, 2.0  # ε_k and m/k
DEMO = torch.tensor([[1.0, 1.0], [4.0, 0.0], [6.0, 5.0]])
A_PSI = [[1.0, 0.5], [-0.5, 2.0]]


class _LinearPsi(nn.Module):
    """ψ(x) = A x."""

    def __init__(self):
        super().__init__()
        self.lin = nn.Linear(D, D, bias=False)
        with torch.no_grad():
            self.lin.weight.copy_(torch.tensor(A_PSI))

    def forward(self, x):
        return self.lin(x)


class _Psi(_LinearPsi):
    """ψ(x) = A x + tanh(x): nonlinear, so ‖ψ(φ(s)) − ψ(φ(s) + g)‖ depends on φ(s) as well as on g."""

    def forward(self, x):
        return self.lin(x) + torch.tanh(x)


def _psi(x):
    return [sum(A_PSI[r][c] * x[c] for c in range(D)) + math.tanh(x[r]) for r in range(D)]


def _dist(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))


class _TableActor(nn.Module):
    """π_h(s) = the i-th row of a parameter table for the i-th sample."""

    def __init__(self, table):
        super().__init__()
        self.table = nn.Parameter(table.clone())

    def forward(self, s):
        return self.table


class _LinearQ(nn.Module):
    """Q(s, a) = a·w."""

    def __init__(self, w):
        super().__init__()
        self.w = nn.Parameter(torch.tensor(w))

    def forward(self, s, a):
        return (a @ self.w)[..., None]


def _loss(relative, table=None, psi=None, **kw):
    kw = {"eta_adjacency": 2.0, "eta_reachability": 3.0, "demo_goals": DEMO, **kw}
    return ManagerLoss(
        _TableActor(torch.zeros(N, D) if table is None else table),
        [_LinearQ([0.5, -1.0]), _LinearQ([0.5, -1.0])],
        adjacency_network=_Psi() if psi is None else psi,
        epsilon=EPS,
        reach_c=C,
        relative=relative,
        goal_dim=D,
        input_keys=["observation"],
        action_low=-torch.full((D,), 10.0),
        action_high=torch.full((D,), 10.0),
        gamma=0.5,
        policy_noise=0.0,
        loss_function="l2",
        **kw,
    )


def _batch():
    gen = torch.Generator().manual_seed(0)
    s = torch.zeros(N, OBS)
    s[:, :D] = 6 * torch.rand(N, D, generator=gen) - 1
    s[:, D:] = 50 * torch.randn(N, OBS - D, generator=gen)  # not φ(s): large, so reading them shows
    g = 3 * torch.randn(N, D, generator=gen)
    g[0] = DEMO[1] - s[0, :D]  # ĝ₀ on a demo point: H = 0
    g[1] = 0.1  # ĝ₁ ≈ φ(s₁): adj = 0
    return TensorDict(
        {
            "observation": s,
            "action": g,
            ("next", "observation"): s + 0.5,
            ("next", "reward"): torch.linspace(-1, 1, N)[:, None],
            ("next", "terminated"): torch.zeros(N, 1, dtype=torch.bool),
        },
        batch_size=[N],
    )


def _hinges_by_hand(s, g):
    """(adj, H) per row, from φ(s) = s[:2] and ĝ = φ(s) + g; H's d̃ = (1/ε)‖ψ(ĝ) − ψ(s^D_j)‖ (k = 1, m = C)."""
    adj, reach = [], []
    for row, gi in zip(s.tolist(), g.tolist()):
        here = row[:D]
        target = [h + x for h, x in zip(here, gi)]
        adj.append(max(_dist(_psi(here), _psi(target)) - EPS, 0.0))
        nearest = min(_dist(_psi(target), _psi(d)) / EPS for d in DEMO.tolist())
        reach.append(max(nearest / C - 1, 0.0))
    return torch.tensor(adj), torch.tensor(reach)


def test_relative_hinges_match_hand_values_and_equal_the_absolute_hinges_at_phi_s_plus_g():
    td = _batch()
    s, g = td["observation"], td["action"]
    adj, reach = _hinges_by_hand(s, g)
    assert adj[1] == 0 and reach[0] == 0 and (adj > 0).sum() >= 2 and (reach > 0).sum() >= 2
    rel = _loss(True).subgoal_hinges(td, g)
    torch.testing.assert_close(rel["adjacency_hinge"], adj)
    torch.testing.assert_close(rel["reachability_hinge"], reach)
    ab = _loss(False).subgoal_hinges(td, s[:, :D] + g)
    torch.testing.assert_close(ab["adjacency_hinge"], adj)
    torch.testing.assert_close(ab["reachability_hinge"], reach)


def test_relative_actor_loss_and_its_gradient_match_hand_values():
    """ψ(x) = A x: per sample, L_i = −g_i·w + η₂[‖A g_i‖ − ε]₊ + η₁[‖A(φ(s_i) + g_i − s^D_{j*})‖/(εC) − 1]₊;
    the critic reads g, the hinges ĝ; L = mean_i L_i, so ∂L/∂g_i = (−w + η₂AᵀAg_i/‖Ag_i‖·1[adj_i > 0]
    + η₁/(εC)·AᵀAΔ_i/‖AΔ_i‖·1[H_i > 0])/N with Δ_i = ĝ_i − s^D_{j*}. ψ's parameters get no gradient."""
    td = _batch()
    psi = _LinearPsi()
    loss = _loss(True, table=td["action"], psi=psi)
    value, meta = loss.actor_loss(td)
    value.backward()
    A = torch.tensor(A_PSI, dtype=torch.float64)
    w = torch.tensor([0.5, -1.0], dtype=torch.float64)
    total, grads = 0.0, []
    for row, gi in zip(td["observation"].double(), td["action"].double()):
        target = row[:D] + gi
        adj = (A @ gi).norm() - EPS
        dists = torch.stack([(A @ (target - d.double())).norm() for d in DEMO])
        j = int(dists.argmin())
        reach = dists[j] / (EPS * C) - 1
        total += -gi @ w + 2.0 * adj.clamp_min(0) + 3.0 * reach.clamp_min(0)
        grad = -w.clone()
        if adj > 0:
            grad += 2.0 * A.T @ A @ gi / (A @ gi).norm()
        if reach > 0:
            delta = target - DEMO[j].double()
            grad += 3.0 / (EPS * C) * A.T @ A @ delta / (A @ delta).norm()
        grads.append(grad / N)
    torch.testing.assert_close(value.double(), total / N, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(loss.actor.table.grad.double(), torch.stack(grads), atol=1e-5, rtol=1e-5)
    assert psi.lin.weight.grad is None and all(p.grad is None for p in loss.critics.parameters())
    assert meta["adjacency_hinge"] > 0 and meta["reachability_hinge"] > 0


def test_reward_form_penalises_the_stored_relative_subgoal_at_phi_s_plus_g():
    """y = r^h − η₁H(ĝ) + γ(1 − term)min Q', ĝ = φ(s) + g with g the stored subgoal."""
    td = _batch()
    loss = _loss(
        True,
        eta_adjacency=0.0,
        demo_goals=None,
        reachability=ReachabilityTerm(DEMO, m=C, k=1.0, epsilon=EPS),
        reach_form="reward",
    )
    seen = {}
    original = loss.target_value

    def spy(tensordict, reward, next_action=None):
        seen["reward"] = reward.clone()
        return original(tensordict, reward, next_action)

    loss.target_value = spy
    _, meta = loss.value_loss(td)
    _, reach = _hinges_by_hand(td["observation"], td["action"])
    torch.testing.assert_close(seen["reward"][:, 0], td["next", "reward"][:, 0] - 3.0 * reach)
    torch.testing.assert_close(meta["reachability_hinge"], reach.mean())
    assert reach.max() > 0


def test_ahead_window_starts_at_the_demo_state_nearest_phi_s_not_g_hat():
    """Demo along the x axis at x = 0..9 (ψ = identity, k = ε = m = 1), window 1. The agent at x = 6 proposes
    g = (−6, 0.5): ĝ = (0, 0.5). The window {6, 7} is anchored at φ(s), so d = ‖ĝ − (6, 0)‖ and H = d − 1; a
    window anchored at ĝ ({0, 1}) would give H = 0, and g read as absolute ({6, 7} from (−6, 0.5)) H = 11.01."""

    class _Identity(nn.Module):
        def forward(self, x):
            return x

    demo = torch.stack([torch.arange(10.0), torch.zeros(10)], -1)
    term = ReachabilityTerm(demo, m=1.0, k=1.0, epsilon=1.0, demo_set="ahead", window=1)
    loss = _loss(True, psi=_Identity(), eta_adjacency=0.0, demo_goals=None, reachability=term)
    s = torch.zeros(2, OBS)
    s[:, 0] = torch.tensor([6.0, 0.0])
    s[:, D:] = 40.0
    g = torch.tensor([[-6.0, 0.5], [6.0, 0.5]])
    td = TensorDict({"observation": s}, batch_size=[2])
    h = loss.reachability_hinge(td, g)
    # row 1: the agent at x = 0, ĝ = (6, 0.5): window {0, 1}, nearest (1, 0), H = ‖(5, 0.5)‖ − 1
    expected = torch.tensor([math.hypot(6.0, 0.5) - 1, math.hypot(5.0, 0.5) - 1])
    torch.testing.assert_close(h, expected)
