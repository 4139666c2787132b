r"""The controllers' similarity shaping with a Φ that differs at every step, against loops written from the math.

A2C (the Maze): :math:`\tilde r_t = r_t + \lambda(\gamma(1 - d_t)\Phi(s_{t+1}, g_{t+1}, a_{t+1}) - \Phi(s_t, g_t, a_t))`,
:math:`\mathbb E_{a\sim\pi}\Phi(s_T, g_T, a)` past a rollout's cut; GAE (or n-step targets) on r̃ inside
k-segments; the policy's advantage :math:`\hat A_t + \lambda\Phi(s_t, g_t, a_t)` (look-ahead correction), the
critic's target :math:`\hat A_t + V_t`. TD3 (Ant, Meta-World): the actor maximises
:math:`Q_1(\bar s, g, \pi) + \lambda\Phi(s, g, \pi)`. A Φ equal at every step, or an action read one row off,
fails these.
"""

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import ProbabilisticActor, ValueOperator
from torchrl.objectives import A2CLoss

from hrlfd.losses.controller import ControllerA2CLoss
from hrlfd.losses.controller_td3 import ControllerTD3Loss
from hrlfd.modules.masking import MaskedObservation
from hrlfd.modules.similarity import SimilarityPotential

# ------------------------------------------------------------------------------------------------------ A2C
GAMMA, LAM, N_ACT = 0.8, 0.5, 4
DEMO_S = torch.tensor([[1.0, 2.0], [4.0, 4.0], [6.0, 1.0], [2.0, 7.0], [8.0, 8.0]])
DEMO_G = torch.tensor([[2.0, 2.0], [5.0, 5.0], [7.0, 0.0], [3.0, 6.0], [9.0, 9.0]])
DEMO_A = torch.tensor([0, 1, 2, 3, 1])
SIGMA_S, SIGMA_G, W = 3.0, 2.5, 2.0
V_W, V_B = [0.3, -0.2, 0.1, 0.4], 0.5
PI_W = [[0.2, -0.1, 0.05, 0.0], [0.0, 0.1, -0.2, 0.1], [-0.1, 0.0, 0.1, 0.2], [0.1, 0.1, 0.0, -0.1]]


class _Linear(nn.Module):
    """x = [s, g] ↦ W x + b, W given row by row (fixed weights: V and π are known in closed form)."""

    def __init__(self, w, b):
        super().__init__()
        self.w = nn.Parameter(torch.tensor(w))
        self.b = nn.Parameter(torch.as_tensor(b, dtype=torch.float32))

    def forward(self, s, g):
        return torch.cat([s, g], -1) @ self.w.T + self.b


def _phi(s, g, a):
    """Φ = max over demo rows with a^D = a of exp(−½(‖s − s^D‖²/σ_s² + w‖g − g^D‖²/σ_g²)), row by row."""
    best = 0.0
    for sd, gd, ad in zip(DEMO_S.tolist(), DEMO_G.tolist(), DEMO_A.tolist()):
        if ad == a:
            ds = sum((x - y) ** 2 for x, y in zip(s, sd)) / SIGMA_S**2
            dg = sum((x - y) ** 2 for x, y in zip(g, gd)) / SIGMA_G**2
            best = max(best, math.exp(-0.5 * (ds + W * dg)))
    return best


def _value(s, g):
    return sum(w * x for w, x in zip(V_W, [*s, *g])) + V_B


def _probs(s, g):
    x = [*s, *g]
    logits = [sum(PI_W[b][i] * x[i] for i in range(4)) for b in range(N_ACT)]
    z = [math.exp(v) for v in logits]
    return [v / sum(z) for v in z]


def _a2c(**kw):
    actor = ProbabilisticActor(
        TensorDictModule(_Linear(PI_W, torch.zeros(N_ACT)), ["observation", "subgoal"], ["logits"]),
        in_keys=["logits"],
        out_keys=["action"],
        distribution_class=torch.distributions.Categorical,
        return_log_prob=True,
    )
    critic = ValueOperator(_Linear([V_W], [V_B]), in_keys=["observation", "subgoal"])
    pot = SimilarityPotential(DEMO_S, DEMO_G, DEMO_A, sigma_s=SIGMA_S, sigma_g=SIGMA_G, subgoal_weight=W)
    return ControllerA2CLoss(actor, critic, gamma=GAMMA, potential=pot, shaping=LAM, **kw)


T = 7
#: env 0: segment ends at 2, the episode terminates at 4 (a short segment), a new one starts at 5 and is cut
#: open at 6; env 1: segments end at 2 and 5, the one begun at 6 is cut after one step.
ENDS = [[2, 4], [2, 5]]
DONES = [[4], []]


def _rollout():
    gen = torch.Generator().manual_seed(3)
    obs = torch.randint(0, 10, (2, T, 2), generator=gen).float()
    sub = torch.randint(0, 10, (2, T, 2), generator=gen).float()
    end = torch.zeros(2, T, 1, dtype=torch.bool)
    done = torch.zeros(2, T, 1, dtype=torch.bool)
    for e in range(2):
        end[e, ENDS[e]] = True
        done[e, DONES[e]] = True
    obs[0, 0], sub[0, 0] = torch.tensor([1.0, 3.0]), torch.tensor([2.0, 3.0])  # near demo row 0 …
    nxt_obs = torch.cat([obs[:, 1:], torch.randint(0, 10, (2, 1, 2), generator=gen).float()], 1)
    nxt_obs[0, 4] = torch.tensor([9.0, 0.0])  # the terminal state is not the next row's (a reset)
    nxt_sub = torch.cat([sub[:, 1:], torch.randint(0, 10, (2, 1, 2), generator=gen).float()], 1)
    action = torch.randint(0, N_ACT, (2, T), generator=gen)
    action[0, 0] = 0  # … with its action: Φ_0 ≈ 0.8
    return TensorDict(
        {
            "observation": obs,
            "subgoal": sub,
            "action": action,
            ("next", "observation"): nxt_obs,
            ("next", "subgoal"): nxt_sub,
            ("next", "replan"): end,
            ("next", "done"): done,
            ("next", "terminated"): done,
            ("next", "intrinsic_reward"): torch.rand(2, T, 1, generator=gen),
        },
        batch_size=[2, T],
    )


def _by_hand(td, gae_lambda=None, nstep=0):
    """(Φ_t, F_t, Â_t, V_t) per env and step from the definitions; Â from GAE(λ_GAE) or the n-step target."""
    out = []
    for e in range(2):
        s, g, a = td["observation"][e].tolist(), td["subgoal"][e].tolist(), td["action"][e].tolist()
        r = td["next", "intrinsic_reward"][e, :, 0].tolist()
        s_T, g_T = td["next", "observation"][e, -1].tolist(), td["next", "subgoal"][e, -1].tolist()
        end = [t in ENDS[e] for t in range(T)]
        phi = [_phi(s[t], g[t], a[t]) for t in range(T)]
        expected_T = sum(p * _phi(s_T, g_T, b) for b, p in enumerate(_probs(s_T, g_T)))
        phi_next = [*phi[1:], expected_T]
        phi_next = [0.0 if t in DONES[e] else phi_next[t] for t in range(T)]
        f = [GAMMA * phi_next[t] - phi[t] for t in range(T)]
        rs = [r[t] + LAM * f[t] for t in range(T)]
        v = [_value(s[t], g[t]) for t in range(T)] + [_value(s_T, g_T)]  # v[T] = V(s_T, g_T)
        adv = [0.0] * T
        if nstep:
            for t in range(T):
                ret, i = 0.0, t
                for j in range(nstep):
                    ret += GAMMA**j * rs[i]
                    if end[i]:
                        break
                    if i == T - 1 or j == nstep - 1:  # past the cut, or n rewards summed: bootstrap
                        ret += GAMMA ** (j + 1) * v[i + 1]
                        break
                    i += 1
                adv[t] = ret - v[t]
        else:
            nxt = 0.0
            for t in reversed(range(T)):
                delta = rs[t] + (0.0 if end[t] else GAMMA * v[t + 1]) - v[t]
                nxt = delta + (0.0 if end[t] else GAMMA * gae_lambda * nxt)
                adv[t] = nxt
        out.append((phi, f, adv, v[:T]))
    return [torch.tensor(list(col)) for col in zip(*out)]


def _fed_to_a2c(monkeypatch, loss, td):
    """The advantage and value target ControllerA2CLoss hands TorchRL's A2C."""
    seen = {}
    original = A2CLoss.forward

    def spy(self, tensordict):
        seen["advantage"] = tensordict.get("advantage")[..., 0].clone()
        seen["value_target"] = tensordict.get("value_target")[..., 0].clone()
        return original(self, tensordict)

    monkeypatch.setattr(A2CLoss, "forward", spy)
    loss(td)
    return seen


@pytest.mark.parametrize(("gae_lambda", "nstep"), [(0.6, 0), (1.0, 0), (1.0, 2)], ids=["gae", "mc", "nstep2"])
@pytest.mark.parametrize("lookahead", [True, False], ids=["lookahead", "plain"])
def test_a2c_targets_and_advantages_match_hand_loops(monkeypatch, gae_lambda, nstep, lookahead):
    td = _rollout()
    loss = _a2c(gae_lambda=gae_lambda, nstep=nstep, lookahead_correction=lookahead)
    phi, f, adv, v = _by_hand(td, gae_lambda, nstep)
    assert len({round(p, 4) for p in phi.flatten().tolist()}) >= 8  # Φ varies along both rollouts
    torch.testing.assert_close(loss.demo_potential(td), phi)
    torch.testing.assert_close(loss.shaping_reward(td)[..., 0], f)
    seen = _fed_to_a2c(monkeypatch, loss, td)
    torch.testing.assert_close(seen["value_target"], adv + v)
    torch.testing.assert_close(seen["advantage"], adv + LAM * phi if lookahead else adv)


def test_a2c_shaping_telescopes_over_the_terminated_episode_and_uses_the_expected_phi_at_the_cut():
    """Env 0's episode (steps 0–4): Σ γ^t F_t = −Φ_0 (Φ = 0 after its end). At each cut (step 6, not done)
    F = γ·Σ_b π(b | s_T, g_T) Φ(s_T, g_T, b) − Φ_6: neither Φ(s_T, g_T, a_6) nor 0."""
    td = _rollout()
    loss = _a2c()
    f = loss.shaping_reward(td)[..., 0]
    phi = loss.demo_potential(td)
    disc = GAMMA ** torch.arange(5.0)
    torch.testing.assert_close((disc * f[0, :5]).sum(), -phi[0, 0])
    assert phi[0, 0] > 0.01
    for e in range(2):
        s_T, g_T = td["next", "observation"][e, -1].tolist(), td["next", "subgoal"][e, -1].tolist()
        expected = sum(p * _phi(s_T, g_T, b) for b, p in enumerate(_probs(s_T, g_T)))
        torch.testing.assert_close(float(f[e, -1]), GAMMA * expected - float(phi[e, -1]))
        taken = _phi(s_T, g_T, int(td["action"][e, -1]))
        assert abs(expected - taken) > 1e-3 and abs(expected) > 1e-3  # the three readings differ here


# ------------------------------------------------------------------------------------------------------ TD3
OBS, ACT, B = 6, 2, 5
TD3_DEMO_S = torch.tensor([[1.0, -1.0, 0.0, 0, 0, 0], [-2.0, 0.5, 0, 0, 0, 0]])
TD3_DEMO_G = torch.tensor([[0.5, 0.5], [-1.0, 0.0]])
TD3_DEMO_A = torch.tensor([[0.3, -0.2], [-0.5, 0.4]])
TD3_SIG_S, TD3_SIG_G, TD3_SIG_A, TD3_W = 1.5, 1.0, 0.5, 2.0
Q_W = torch.tensor([0.7, -0.3])


class _TableActor(nn.Module):
    """π(s̄, g) = the i-th row of a parameter table for the i-th sample (so ∂L/∂a_i is a parameter's gradient)."""

    def __init__(self, table):
        super().__init__()
        self.table = nn.Parameter(table.clone())

    def forward(self, s, g):
        return self.table


class _LinearQ(nn.Module):
    """Q(s̄, g, a) = a·w (a parameter, frozen by the actor's step)."""

    def __init__(self):
        super().__init__()
        self.w = nn.Parameter(Q_W.clone())

    def forward(self, s, g, a):
        return (a @ self.w)[..., None]


def _td3(lookahead):
    gen = torch.Generator().manual_seed(1)
    pot = SimilarityPotential(
        TD3_DEMO_S,
        TD3_DEMO_G,
        TD3_DEMO_A,
        sigma_s=TD3_SIG_S,
        sigma_g=TD3_SIG_G,
        sigma_a=TD3_SIG_A,
        subgoal_weight=TD3_W,
    )
    actor = MaskedObservation(_TableActor(0.6 * torch.randn(B, ACT, generator=gen)))
    return ControllerTD3Loss(
        actor,
        [MaskedObservation(_LinearQ()), MaskedObservation(_LinearQ())],
        potential=pot,
        shaping=0.7,
        lookahead_correction=lookahead,
        action_low=-torch.ones(ACT),
        action_high=torch.ones(ACT),
        policy_noise=0.0,
    )


def _td3_batch():
    gen = torch.Generator().manual_seed(2)
    s = torch.randn(B, OBS, generator=gen)
    s[:, :2] = TD3_DEMO_S[torch.tensor([0, 1, 0, 1, 0]), :2] + 0.3 * torch.randn(B, 2, generator=gen)
    return TensorDict(
        {
            "observation": s,  # x, y near the demo's: Φ reads them, the masked networks do not
            "subgoal": TD3_DEMO_G[torch.tensor([0, 1, 1, 1, 0])] + 0.2 * torch.randn(B, 2, generator=gen),
            "action": torch.rand(B, ACT, generator=gen) * 2 - 1,  # stored actions: not what the actor reads
        },
        batch_size=[B],
    )


def _td3_phi_and_grad(s, g, a):
    """Φ(s, g, a) with the Gaussian action kernel, and ∂Φ/∂a = −Φ(a − a^D_{j*})/σ_a² at the best row j*."""
    best, grad = -1.0, None
    for sd, gd, ad in zip(TD3_DEMO_S.tolist(), TD3_DEMO_G.tolist(), TD3_DEMO_A.tolist()):
        ds = sum((s[i] - sd[i]) ** 2 for i in range(2)) / TD3_SIG_S**2  # φ(s) = s[:2]
        dg = sum((x - y) ** 2 for x, y in zip(g, gd)) / TD3_SIG_G**2
        da = sum((x - y) ** 2 for x, y in zip(a, ad)) / TD3_SIG_A**2
        h = math.exp(-0.5 * (ds + TD3_W * dg + da))
        if h > best:
            best, grad = h, [-h * (x - y) / TD3_SIG_A**2 for x, y in zip(a, ad)]
    return best, grad


@pytest.mark.parametrize("lookahead", [True, False], ids=["lookahead", "plain"])
def test_td3_actor_maximises_q_plus_lambda_phi_at_its_own_action(lookahead):
    """L_π = −mean_i [a_i·w + λΦ(s_i, g_i, a_i)] with a_i = π(s̄_i, g_i), Φ on the full state (x, y included);
    ∂L/∂a_i = −(w + λ∂Φ/∂a_i)/B. Without the correction: −mean a_i·w, ∂L/∂a_i = −w/B."""
    loss, td = _td3(lookahead), _td3_batch()
    table = loss.actor.net.table
    a = table.detach().tolist()
    s, g = td["observation"].tolist(), td["subgoal"].tolist()
    phis, grads = zip(*(_td3_phi_and_grad(s[i], g[i], a[i]) for i in range(B)))
    q = (table.detach() @ Q_W).tolist()
    lam = 0.7 if lookahead else 0.0
    expected = -sum(q[i] + lam * phis[i] for i in range(B)) / B
    value, meta = loss.actor_loss(td)
    torch.testing.assert_close(value, torch.tensor(expected))
    value.backward()
    expected_grad = torch.tensor(
        [[-(Q_W[j].item() + lam * grads[i][j]) / B for j in range(ACT)] for i in range(B)]
    )
    torch.testing.assert_close(table.grad, expected_grad)
    assert all(c.net.w.grad is None for c in loss.critics)
    if lookahead:
        torch.testing.assert_close(meta["lookahead_potential"], torch.tensor(sum(phis) / B))
        assert min(phis) > 0.01 and max(phis) - min(phis) > 0.05  # Φ is on and differs across samples
        stored = [_td3_phi_and_grad(s[i], g[i], td["action"][i].tolist())[0] for i in range(B)]
        assert abs(sum(stored) - sum(phis)) > 1e-2  # Φ at the stored actions would read otherwise
    else:
        assert "lookahead_potential" not in meta


def test_td3_phi_stored_at_insertion_is_the_hand_phi_and_the_critic_loss_is_unchanged():
    """``store_potential`` as a write-time transform of TorchRL's replay buffer: every stored row carries
    Φ(s_t, g_t, a_t) by hand; the value loss on a sample reads it (the potential runs only at s') and equals the
    value loss that computes Φ(s_t, g_t, a_t) itself."""
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

    loss, td = _td3(True), _td3_batch()
    td["next"] = TensorDict(
        {
            "observation": td["observation"].flip(0),
            "subgoal": td["subgoal"].flip(0),
            "intrinsic_reward": torch.linspace(-1, 0, B)[:, None],
            "terminated": torch.tensor([False, False, True, False, False])[:, None],
        },
        batch_size=[B],
    )
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10), batch_size=B)
    rb.append_transform(loss.store_potential, invert=True)
    rb.extend(td.clone())
    stored = rb.storage[:B]
    s, g, a = td["observation"].tolist(), td["subgoal"].tolist(), td["action"].tolist()
    by_hand = torch.tensor([[_td3_phi_and_grad(s[i], g[i], a[i])[0]] for i in range(B)])
    torch.testing.assert_close(stored["potential"], by_hand)
    calls = []
    loss.potential.register_forward_hook(lambda _m, args, _out: calls.append(args[0].shape[0]))
    torch.manual_seed(0)
    with_stored, meta = loss.value_loss(stored)
    assert calls == [B]  # Φ at (s', g', a') only
    torch.manual_seed(0)
    computed, meta2 = loss.value_loss(td)
    assert calls == [B, B, B]
    torch.testing.assert_close(with_stored, computed)
    torch.testing.assert_close(meta["demo_potential"], by_hand.mean())
    torch.testing.assert_close(meta["shaping_reward"], meta2["shaping_reward"])
