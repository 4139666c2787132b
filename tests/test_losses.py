import pytest
import torch
from tensordict import TensorDict
from torch import nn

from hrlfd.losses.adjacency import AdjacencyLoss, adjacency_hinge
from hrlfd.losses.controller import ControllerA2CLoss
from hrlfd.losses.manager import ManagerLoss
from hrlfd.losses.reachability import ReachabilityTerm
from hrlfd.losses.shaping import check_shaping, similarity_shaping
from hrlfd.losses.td3 import GoalTD3Loss
from hrlfd.modules.networks import ScaledSquash, mlp
from hrlfd.modules.similarity import SimilarityPotential


def test_adjacency_hinge_zero_inside_positive_outside():
    here = torch.zeros(3, 4)
    goal = torch.tensor([[0.5, 0, 0, 0], [1.1, 0, 0, 0], [3.0, 0, 0, 0]])
    h = adjacency_hinge(here, goal, epsilon=1.1)
    assert h[0] == 0 and h[1].abs() < 1e-5
    torch.testing.assert_close(h[2], torch.tensor(1.9))


def test_reachability_term_through_psi_uses_nearest_demo_point_and_margin():
    demo = torch.tensor([[0.0, 0.0], [10.0, 0.0]])
    goal = torch.tensor([[9.5, 0.0], [5.0, 0.0], [10.0, 2.2]])
    psi = _Identity()
    # d̃ = (k/ε)‖ψ(ĝ) − ψ(s^D)‖, H = [d̃/m − 1]₊ = [‖Δψ‖/(c·ε) − 1]₊ with m = c·k
    term = ReachabilityTerm(demo, m=10.0, k=10.0, epsilon=1.1)
    h = term(torch.zeros_like(goal), goal, psi)
    assert h[0] == 0  # within m steps of the nearest demo point
    torch.testing.assert_close(h[1], torch.tensor(5.0 / 1.1 - 1))
    torch.testing.assert_close(h[2], torch.tensor(2.2 / 1.1 - 1), atol=1e-5, rtol=0)
    # a wider reachable region (m = 2k) forgives more
    assert ReachabilityTerm(demo, m=20.0, k=10.0, epsilon=1.1)(torch.zeros_like(goal), goal, psi)[2] == 0


def test_similarity_shaping_is_gamma_phi_next_minus_phi_and_zero_past_a_stop():
    phi = torch.tensor([0.5, 0.2, 0.9])
    phi_next = torch.tensor([0.4, 0.7, 0.3])
    stop = torch.tensor([False, True, False])
    f = similarity_shaping(phi, phi_next, 0.9, stop)
    torch.testing.assert_close(f, torch.tensor([0.9 * 0.4 - 0.5, -0.2, 0.9 * 0.3 - 0.9]))
    torch.testing.assert_close(similarity_shaping(phi, phi_next, 0.9), 0.9 * phi_next - phi)
    torch.testing.assert_close(similarity_shaping(phi, phi_next, 0.9, stop.float()), f)


@pytest.mark.parametrize("shaping, potential, message", [(-0.5, None, "must be ≥ 0"), (1.0, None, "needs a")])
def test_check_shaping_names_the_problem(shaping, potential, message):
    with pytest.raises(ValueError, match=message):
        check_shaping(shaping, potential)
    assert check_shaping(0, None) == 0.0


class _Identity(nn.Module):
    def forward(self, x):
        return x


def test_adjacency_loss_matches_formula():
    loss = AdjacencyLoss(_Identity(), margin_pos=1.0, margin_neg=1.2)
    td = TensorDict(
        cell_a=torch.zeros(4, 2),
        cell_b=torch.tensor([[0.5, 0], [3.0, 0], [0.2, 0], [5.0, 0]]),
        label=torch.tensor([1.0, 1.0, 0.0, 0.0]),
        batch_size=[4],
    )
    out = loss(td)
    # positives: [0.5-1]+=0, [3-1]+=2 ; negatives: [1.2-0.2]+=1, [1.2-5]+=0 ; each averaged over the batch
    torch.testing.assert_close(out["loss_adjacency"], torch.tensor(2 / 4 + 1 / 4), atol=1e-5, rtol=0)


def test_similarity_potential_values():
    demo_s = torch.tensor([[1.0, 1.0], [5.0, 5.0]])
    demo_g = torch.tensor([[3.0, 3.0], [7.0, 7.0]])
    demo_a = torch.tensor([0, 2])
    pot = SimilarityPotential(demo_s, demo_g, demo_a, sigma_s=1.0, sigma_g=1.0, subgoal_weight=2.0)
    s = torch.tensor([[1.0, 1.0], [1.0, 1.0], [2.0, 1.0]])
    g = torch.tensor([[3.0, 3.0], [3.0, 3.0], [3.0, 3.0]])
    a = torch.tensor([0, 1, 0])
    phi = pot(s, g, a)
    torch.testing.assert_close(phi[0], torch.tensor(1.0))  # identical triplet
    assert phi[1] == 0  # no demo triplet with that action
    torch.testing.assert_close(phi[2], torch.exp(torch.tensor(-0.5)))
    no_actions = SimilarityPotential(demo_s, demo_g, None)
    assert no_actions(s, g, None)[1] == 1.0  # state/subgoal-only demos ignore actions
    cont = SimilarityPotential(demo_s, demo_g, torch.tensor([[0.0], [1.0]]), sigma_a=1.0)
    torch.testing.assert_close(cont(s[:1], g[:1], torch.tensor([[1.0]])), torch.exp(torch.tensor([-0.5])))


def test_similarity_potential_matches_the_exact_exponent_far_from_the_origin():
    """Coordinates near 20 and a batch on the demo: the matmul form keeps the float64 value to 1e-4."""
    gen = torch.Generator().manual_seed(0)
    demo_s = 20 + torch.randn(300, 6, generator=gen)
    demo_g, demo_a = torch.randn(300, 2, generator=gen), 10 * torch.randn(300, 3, generator=gen)
    pot = SimilarityPotential(
        demo_s, demo_g, demo_a, sigma_s=0.5, sigma_g=2.0, sigma_a=4.0, subgoal_weight=3.0
    )
    s = demo_s[:64] + 0.01 * torch.randn(64, 6, generator=gen)
    g, a = demo_g[:64] + 0.01, demo_a[:64] - 0.02
    x = torch.cat([s[:, :2] / 0.5, 3**0.5 * g / 2.0, a / 4.0], -1).double()
    d = torch.cat([demo_s[:, :2] / 0.5, 3**0.5 * demo_g / 2.0, demo_a / 4.0], -1).double()
    exact = (-0.5 * (x[:, None] - d[None]).square().sum(-1)).amax(-1).exp()
    assert (pot(s, g, a).double() - exact).abs().max() < 1e-4 and exact.min() > 0.5
    assert set(pot.state_dict()) == {"state_dims", "demo_features", "demo_actions"}  # derived rows not saved
    other = SimilarityPotential(
        demo_s + 1, demo_g, demo_a, sigma_s=0.5, sigma_g=2.0, sigma_a=4.0, subgoal_weight=3.0
    )
    other.load_state_dict(pot.state_dict())  # the derived rows follow the loaded demo
    torch.testing.assert_close(other(s, g, a), pot(s, g, a))


def _a2c(potential=None, coef=0.0, gamma=0.9):
    from tensordict.nn import TensorDictModule
    from torchrl.modules import ProbabilisticActor, ValueOperator

    actor = ProbabilisticActor(
        TensorDictModule(mlp(4, 4, 16), ["observation", "subgoal"], ["logits"]),
        in_keys=["logits"],
        out_keys=["action"],
        distribution_class=torch.distributions.Categorical,
        return_log_prob=True,
    )
    critic = ValueOperator(mlp(4, 1, 16), in_keys=["observation", "subgoal"])
    return ControllerA2CLoss(actor, critic, gamma=gamma, potential=potential, shaping=coef)


def _episode(T=12, k=4, done_last=True):
    torch.manual_seed(1)
    obs = torch.randint(0, 10, (1, T, 2)).float()
    nxt_obs = torch.cat([obs[:, 1:], obs[:, -1:]], 1)
    sub = torch.randint(0, 10, (1, T, 2)).float()
    end = torch.zeros(1, T, 1, dtype=torch.bool)
    end[:, k - 1 :: k] = True
    done = torch.zeros(1, T, 1, dtype=torch.bool)
    done[:, -1] = done_last
    end |= done
    return TensorDict(
        {
            "observation": obs,
            "subgoal": sub,
            "action": torch.randint(0, 4, (1, T)),
            ("next", "observation"): nxt_obs,
            ("next", "subgoal"): sub,
            ("next", "replan"): end,
            ("next", "done"): done,
            ("next", "terminated"): done,
            ("next", "intrinsic_reward"): torch.rand(1, T, 1),
        },
        batch_size=[1, T],
    )


def test_shaping_telescopes_over_an_episode():
    td = _episode()
    pot = SimilarityPotential(
        td["observation"][0], td["subgoal"][0], td["action"][0], sigma_s=3.0, sigma_g=3.0
    )
    loss = _a2c(pot, 1.0, gamma=0.9)
    F = loss.shaping_reward(td).squeeze(-1)[0]
    phi0 = loss.demo_potential(td)[0, 0]
    disc = 0.9 ** torch.arange(F.shape[0]).float()
    torch.testing.assert_close((disc * F).sum(), -phi0, atol=1e-5, rtol=0)


def test_segment_returns_truncate_at_segment_ends():
    td = _episode(T=8, k=4)
    loss = _a2c(gamma=0.5)
    r = td["next", "intrinsic_reward"]
    G = loss.segment_returns(td, r)[0, :, 0]
    rr = r[0, :, 0]
    torch.testing.assert_close(G[3], rr[3])  # last step of the first segment: no bootstrap
    torch.testing.assert_close(G[0], rr[0] + 0.5 * rr[1] + 0.25 * rr[2] + 0.125 * rr[3])
    out = loss(td)
    assert {"loss_objective", "loss_critic", "loss_entropy", "shaping_reward"} <= set(out.keys())


def test_one_step_advantage_with_lookahead_correction():
    """λ_GAE = 0: Â_t + λΦ_t = r_t + λγΦ_{t+1} + γV_{t+1} − V_t inside a segment (Wiewiora's look-ahead advice)."""
    td = _episode(T=8, k=4)
    pot = SimilarityPotential(
        td["observation"][0], td["subgoal"][0], td["action"][0], sigma_s=3.0, sigma_g=3.0
    )
    loss = _a2c(pot, 0.5, gamma=0.9)
    loss.gae_lambda = 0.0
    r = td["next", "intrinsic_reward"]
    F = loss.shaping_reward(td)
    adv, v = loss.segment_advantages(td, r + 0.5 * F)
    phi = loss.demo_potential(td).unsqueeze(-1)
    t = 1  # inside the first segment: the next row is the same segment
    expected = r[0, t] + 0.5 * 0.9 * phi[0, t + 1] + 0.9 * v[0, t + 1] - v[0, t]
    torch.testing.assert_close(adv[0, t] + 0.5 * phi[0, t], expected, atol=1e-5, rtol=0)
    t = 3  # a segment's last step: no bootstrap
    torch.testing.assert_close(adv[0, t], r[0, t] + 0.5 * F[0, t] - v[0, t], atol=1e-5, rtol=0)


def test_gae_one_is_the_monte_carlo_segment_return():
    td = _episode(T=8, k=4)
    loss = _a2c(gamma=0.5)
    r = td["next", "intrinsic_reward"]
    adv, v = loss.segment_advantages(td, r, gae_lambda=1.0)
    rr = r[0, :, 0]
    torch.testing.assert_close((adv + v)[0, 4, 0], rr[4] + 0.5 * rr[5] + 0.25 * rr[6] + 0.125 * rr[7])


def test_shaping_needs_a_potential():
    with pytest.raises(ValueError, match="needs a demonstration potential"):
        _a2c(None, 1.0)


def _manager(eta_adj=20.0, eta_reach=20.0, demo=True):
    actor = ScaledSquash(mlp(2, 2, 16), torch.zeros(2), torch.tensor([13.0, 17.0]), "sigmoid")
    critics = [mlp(4, 1, 16), mlp(4, 1, 16)]
    anet = nn.Linear(2, 2)  # ψ(x) = 2x: embedding distances of a few cells exceed ε_k
    with torch.no_grad():
        anet.weight.copy_(2 * torch.eye(2))
        anet.bias.zero_()
    loss = ManagerLoss(
        actor,
        critics,
        adjacency_network=anet,
        demo_goals=torch.tensor([[11.0, 1.0], [10.0, 5.0]]) if demo else None,
        eta_adjacency=eta_adj,
        eta_reachability=eta_reach,
        input_keys=["observation"],
        action_low=torch.zeros(2),
        action_high=torch.tensor([13.0, 17.0]),
        policy_noise=0.0,
        loss_function="l2",
    )
    return loss, anet


def _hl_batch(n=16):
    return TensorDict(
        {
            "observation": torch.rand(n, 2) * 10,
            "action": torch.rand(n, 2) * 10,
            ("next", "observation"): torch.rand(n, 2) * 10,
            ("next", "reward"): torch.rand(n, 1),
            ("next", "terminated"): torch.zeros(n, 1, dtype=torch.bool),
        },
        batch_size=[n],
    )


def test_manager_hinges_reach_actor_not_adjacency_net():
    loss, anet = _manager()
    td = _hl_batch()
    a_loss, meta = loss.actor_loss(td)
    a_loss.backward()
    assert all(p.grad is None for p in anet.parameters())
    assert all(p.grad is None for p in loss.critics.parameters())
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in loss.actor.parameters())
    assert meta["adjacency_hinge"] > 0 and meta["reachability_hinge"] > 0
    torch.testing.assert_close(meta["loss_reachability_hinge"], 20 * meta["reachability_hinge"])
    off, _ = _manager(0.0, 0.0, demo=False)
    _, meta0 = off.actor_loss(td)
    assert meta0["adjacency_hinge"] == 0 and meta0["reachability_hinge"] == 0


def test_reachability_needs_demo():
    with pytest.raises(ValueError, match="needs a demonstration"):
        _manager(20.0, 20.0, demo=False)


class _ConstQ(nn.Module):
    def __init__(self, value):
        super().__init__()
        self.value = value
        self.w = nn.Parameter(torch.zeros(1))

    def forward(self, *xs):
        return torch.full((*xs[0].shape[:-1], 1), self.value) + 0 * self.w


def test_td3_target_uses_min_of_twin_critics_and_terminal_mask():
    actor = nn.Linear(2, 2)
    loss = GoalTD3Loss(
        actor,
        [_ConstQ(3.0), _ConstQ(5.0)],
        input_keys=["observation"],
        action_low=-torch.ones(2),
        action_high=torch.ones(2),
        gamma=0.5,
        policy_noise=0.0,
    )
    td = _hl_batch(2)
    td["next", "terminated"] = torch.tensor([[False], [True]])
    y = loss.target_value(td, td["next", "reward"])
    torch.testing.assert_close(y, td["next", "reward"] + torch.tensor([[1.5], [0.0]]))


def test_polyak_update():
    actor = nn.Linear(2, 2)
    loss = GoalTD3Loss(
        actor,
        [mlp(4, 1, 8), mlp(4, 1, 8)],
        input_keys=["observation"],
        action_low=-torch.ones(2),
        action_high=torch.ones(2),
    )
    before = loss.actor_target.weight.clone()
    with torch.no_grad():
        actor.weight.add_(1.0)
    loss.update_targets(0.1)
    torch.testing.assert_close(loss.actor_target.weight, before + 0.1 * (actor.weight - before))


def _phi_by_hand(s, g, a, demo_s, demo_g, demo_a, sigma_s, sigma_g, w):
    """max over demo rows with a^D = a of exp(−½(‖s − s^D‖²/σ_s² + w‖g − g^D‖²/σ_g²)), one row at a time."""
    best = 0.0
    for sd, gd, ad in zip(demo_s.tolist(), demo_g.tolist(), demo_a.tolist()):
        if ad != a:
            continue
        ds = sum((x - y) ** 2 for x, y in zip(s, sd)) / sigma_s**2
        dg = sum((x - y) ** 2 for x, y in zip(g, gd)) / sigma_g**2
        best = max(best, float(torch.exp(torch.tensor(-0.5 * (ds + w * dg)))))
    return best


@pytest.mark.parametrize("done_last", [True, False], ids=["episode-end", "rollout-cut"])
def test_shaping_with_a_varying_potential_matches_hand_values(done_last):
    """F_t = γΦ_{t+1} − Φ_t step by step with a Φ that differs at every step (a demo that is not the episode);
    at an episode's end Φ_{T} = 0, at a rollout cut Φ_T = E_{a∼π}Φ(s_T, g_T, a)."""
    td = _episode(T=6, k=3, done_last=done_last)
    demo_s = torch.tensor([[1.0, 2.0], [4.0, 4.0], [6.0, 1.0]])
    demo_g = torch.tensor([[2.0, 2.0], [5.0, 5.0], [7.0, 0.0]])
    demo_a = torch.tensor([0, 1, 2])
    pot = SimilarityPotential(demo_s, demo_g, demo_a, sigma_s=4.0, sigma_g=3.0, subgoal_weight=2.0)
    gamma = 0.8
    loss = _a2c(pot, 1.0, gamma=gamma)
    s, g, a = td["observation"][0], td["subgoal"][0], td["action"][0]
    phi = [
        _phi_by_hand(s[t].tolist(), g[t].tolist(), int(a[t]), demo_s, demo_g, demo_a, 4.0, 3.0, 2.0)
        for t in range(6)
    ]
    assert len({round(p, 6) for p in phi}) > 2  # the potential does vary along the episode
    torch.testing.assert_close(loss.demo_potential(td)[0], torch.tensor(phi), atol=1e-6, rtol=0)
    F = loss.shaping_reward(td)[0, :, 0]
    for t in range(5):
        torch.testing.assert_close(F[t], torch.tensor(gamma * phi[t + 1] - phi[t]), atol=1e-6, rtol=0)
    s_T, g_T = td["next", "observation"][0, -1], td["next", "subgoal"][0, -1]
    probs = loss._action_probs(s_T[None], g_T[None])[0]
    phi_T = 0.0
    if not done_last:
        for b in range(4):
            phi_T += float(probs[b]) * _phi_by_hand(
                s_T.tolist(), g_T.tolist(), b, demo_s, demo_g, demo_a, 4.0, 3.0, 2.0
            )
    torch.testing.assert_close(F[5], torch.tensor(gamma * phi_T - phi[5]), atol=1e-6, rtol=0)


def test_lookahead_correction_adds_back_the_taken_actions_potential():
    td = _episode(T=6, k=3)
    demo_s, demo_g, demo_a = td["observation"][0, :3], td["subgoal"][0, :3] + 1, td["action"][0, :3]
    pot = SimilarityPotential(demo_s, demo_g, demo_a, sigma_s=2.0, sigma_g=2.0)
    plain, corrected = _a2c(pot, 0.5), _a2c(pot, 0.5)
    corrected.load_state_dict(plain.state_dict())
    plain.lookahead_correction = False
    phi = plain.demo_potential(td)
    assert phi.max() > 0
    captured = {}
    for name, module in (("plain", plain), ("corrected", corrected)):
        original = type(module).__mro__[1].forward

        def spy(self, tensordict, _name=name, _original=original):
            captured[_name] = tensordict.get("advantage").clone()
            return _original(self, tensordict)

        type(module).__mro__[1].forward, saved = spy, original
        try:
            module(td)
        finally:
            type(module).__mro__[1].forward = saved
    torch.testing.assert_close(
        captured["corrected"] - captured["plain"], 0.5 * phi.unsqueeze(-1), atol=1e-6, rtol=0
    )


def test_nstep_targets_sum_n_rewards_then_bootstrap_inside_segments():
    td = _episode(T=6, k=4, done_last=False)  # segments [0..3], [4..5] cut by the rollout's end
    loss = _a2c(gamma=0.5)
    r = td["next", "intrinsic_reward"]
    G, V = loss.segment_nstep_returns(td, r, 2)
    v_T = loss._critic_value(td["next", "observation"][:, -1:], td["next", "subgoal"][:, -1:])[0, 0, 0]
    rr, v = r[0, :, 0], V[0, :, 0]
    G = G[0, :, 0]
    torch.testing.assert_close(G[0], rr[0] + 0.5 * rr[1] + 0.25 * v[2])
    torch.testing.assert_close(G[2], rr[2] + 0.5 * rr[3])  # the segment ends at 3: no bootstrap
    torch.testing.assert_close(G[3], rr[3])
    torch.testing.assert_close(G[4], rr[4] + 0.5 * rr[5] + 0.25 * v_T)  # past the cut: V(s_T, g_T)
    torch.testing.assert_close(G[5], rr[5] + 0.5 * v_T)
    one, _ = loss.segment_nstep_returns(td, r, 1)
    adv0, v0 = loss.segment_advantages(td, r, gae_lambda=0.0)
    torch.testing.assert_close(one, adv0 + v0)  # 1-step = GAE(0)
    loss.nstep = 2
    out = loss(td)
    assert torch.isfinite(out["loss_critic"])
    with pytest.raises(ValueError, match="nstep"):
        ControllerA2CLoss(loss.actor_network, loss.critic_network, nstep=-1)
