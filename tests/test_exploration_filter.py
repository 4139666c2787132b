r"""HRAC's adjacency-filtered exploration in :class:`ManagerStep` ("noisy" mode with ψ and candidates), replayed:

.. math::
    c_j = \mathrm{clip}(\pi_h(s) + \sigma\epsilon_j,\ g_{lo},\ g_{hi}),\ j = 1..n,\qquad
    \mathcal C = \{c_j : \lVert\psi(\phi(s)) - \psi(\hat c_j)\rVert < \varepsilon\},

ĉ = φ(s) + c (relative) or c (absolute); g is drawn uniformly from 𝒞, or is π_h(s) when 𝒞 is empty. The
candidates are rebuilt from the same seed (one ε per env, candidate and goal dimension) and 𝒞 by brute force;
the output must be a member of 𝒞, or the noise-free goal exactly when 𝒞 is empty."""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn

from hrlfd.modules.hierarchical import ManagerStep

LOW, HIGH = torch.tensor([0.0, -1.0]), torch.tensor([10.0, 4.0])


class _FromObservation(nn.Module):
    """π_h(s) = s[2:4]: each row's noise-free goal is set by the test."""

    def forward(self, s):
        return s[..., 2:4]


class _Psi(nn.Module):
    """ψ(x) = (3x₀, x₀ + x₁): not the identity, so ε is a ψ-space radius."""

    def forward(self, x):
        return torch.stack([3 * x[..., 0], x[..., 0] + x[..., 1]], -1)


def _psi(x):
    return [3 * x[0], x[0] + x[1]]


def _step(relative, noise=0.8, n=6, threshold=2.0, psi=None):
    manager = TensorDictModule(_FromObservation(), ["observation"], ["action"])
    return ManagerStep(
        manager,
        low=LOW,
        high=HIGH,
        relative=relative,
        noise_std=noise,
        adjacency=_Psi() if psi is None else psi,
        n_candidates=n,
        adjacency_threshold=threshold,
        mode="noisy",
    )


def _states(shape, relative, seed=0):
    """(…, 5) observations: φ(s) = s[:2], the noise-free goal s[2:4] (near the box's edges in some rows, so the
    clip acts), s[4] unused."""
    gen = torch.Generator().manual_seed(seed)
    s = torch.rand(*shape, 5, generator=gen)
    s[..., :2] = LOW + (HIGH - LOW) * torch.rand(*shape, 2, generator=gen)
    near = torch.rand(*shape, 1, generator=gen) < 0.6  # a goal about a cell from the agent, or far from it
    step = 0.4 * torch.randn(*shape, 2, generator=gen)
    far = 10 * torch.rand(*shape, 2, generator=gen)
    s[..., 2:4] = torch.where(near, step, far) + (0 if relative else s[..., :2])
    return s


def _td(s, replan=None):
    lead = s.shape[:-1]
    replan = torch.ones(*lead, 1, dtype=torch.bool) if replan is None else replan
    return TensorDict(
        {"observation": s, "subgoal": torch.full((*lead, 2), -7.0), "replan": replan}, batch_size=lead
    )


def _candidates_by_hand(s, eps, noise, relative, threshold):
    """Per row: the clipped candidates and which of them lie within ε of φ(s) in ψ-space."""
    out = []
    for row, e in zip(s.reshape(-1, 5).tolist(), eps.reshape(-1, *eps.shape[-2:]).tolist()):
        here, g = row[:2], row[2:4]
        cands, ok = [], []
        for ej in e:
            c = [min(max(g[i] + noise * ej[i], float(LOW[i])), float(HIGH[i])) for i in range(2)]
            target = [here[i] + c[i] for i in range(2)] if relative else c
            d = sum((x - y) ** 2 for x, y in zip(_psi(here), _psi(target))) ** 0.5
            cands.append(c)
            ok.append(d < threshold)
        out.append((g, cands, ok))
    return out


@pytest.mark.parametrize("relative", [False, True], ids=["absolute", "relative"])
def test_each_pick_is_a_qualifying_candidate_or_the_noise_free_goal(relative):
    """Envs in a (3, 40) batch; the candidates rebuilt from the seed, 𝒞 by brute force in ψ-space."""
    shape, noise, n, threshold = (3, 40), 0.8, 6, 2.0
    s = _states(shape, relative)
    step = _step(relative, noise, n, threshold)
    torch.manual_seed(4)
    g = step.propose(_td(s))
    torch.manual_seed(4)
    eps = torch.randn(*shape, n, 2)
    assert g.shape == (*shape, 2)
    picks = g.reshape(-1, 2).tolist()
    n_fallback = n_partial = 0
    for (g0, cands, ok), pick in zip(_candidates_by_hand(s, eps, noise, relative, threshold), picks):
        allowed = [c for c, k in zip(cands, ok) if k]
        if not allowed:
            n_fallback += 1
            assert pick == pytest.approx(g0, abs=1e-6)
        else:
            n_partial += not all(ok)
            assert any(pick == pytest.approx(c, abs=1e-6) for c in allowed), (pick, allowed)
    assert n_fallback > 5 and n_partial > 5  # both branches, and rows where 𝒞 is a strict subset
    raw = s[..., None, 2:4] + noise * eps
    assert ((raw < LOW) | (raw > HIGH)).any(-1).sum() > 20  # and the clip acted on many candidates


def test_the_pick_is_uniform_over_the_qualifying_candidates():
    """Over many rows, the chosen candidate's rank in 𝒞 (by index, and by distance) is uniform: a rule that
    takes the first or the nearest qualifying candidate would put rank 0 every time."""
    rows, noise, n, threshold = 2000, 1.0, 8, 2.0
    s = torch.zeros(rows, 5)
    s[:, :2] = torch.tensor([5.0, 1.0])
    s[:, 2:4] = torch.tensor([5.2, 1.1])  # absolute, a few cells of ψ-space around the agent
    step = _step(False, noise, n, threshold)
    torch.manual_seed(1)
    g = step.propose(_td(s))
    torch.manual_seed(1)
    eps = torch.randn(rows, n, 2)
    by_index, by_distance, expected = [], [], 0.0
    for (_, cands, ok), pick in zip(_candidates_by_hand(s, eps, noise, False, threshold), g.tolist()):
        allowed = [c for c, k in zip(cands, ok) if k]
        if len(allowed) < 2:
            continue
        j = next(i for i, c in enumerate(allowed) if pick == pytest.approx(c, abs=1e-6))
        dist = [sum((x - y) ** 2 for x, y in zip(_psi([5.0, 1.0]), _psi(c))) for c in allowed]
        by_index.append(j / (len(allowed) - 1))
        by_distance.append(sorted(dist).index(dist[j]) / (len(allowed) - 1))
        expected += 1 / len(allowed)
    m = len(by_index)
    assert m > 1500
    for ranks in (by_index, by_distance):
        assert abs(sum(ranks) / m - 0.5) < 0.03  # the mean normalised rank of a uniform pick
        assert abs(sum(r == 0 for r in ranks) - expected) < 4 * expected**0.5 + 10


def test_the_threshold_is_strict_and_measured_in_psi_space():
    """ψ ≡ 0: every distance is exactly 0. ε = 0 admits none (0 < 0 is false): the noise-free goal everywhere;
    any ε > 0 admits all: noisy picks everywhere."""

    class _Zero(nn.Module):
        def forward(self, x):
            return 0 * x

    s = _states((50,), relative=False)
    torch.manual_seed(0)
    g = _step(False, threshold=0.0, psi=_Zero()).propose(_td(s))
    torch.testing.assert_close(g, s[:, 2:4])
    torch.manual_seed(0)
    g = _step(False, threshold=1e-6, psi=_Zero()).propose(_td(s))
    assert (g != s[:, 2:4]).any(-1).all()


def test_relative_and_absolute_readings_of_the_same_candidates_differ_by_phi_s():
    """The same seed, the same candidates c (π_h(s) = s[2:4] in both): relative tests φ(s) + c, absolute tests c.
    With the agent far from the origin and c near 0 every relative candidate qualifies and no absolute one does."""
    s = torch.zeros(30, 5)
    s[:, :2] = torch.tensor([8.0, 3.0])
    s[:, 2:4] = torch.tensor([0.2, 0.1])
    torch.manual_seed(2)
    rel = _step(True, noise=0.1, threshold=2.0).propose(_td(s))
    torch.manual_seed(2)
    ab = _step(False, noise=0.1, threshold=2.0).propose(_td(s))
    torch.testing.assert_close(ab, s[:, 2:4])  # ‖ψ(8, 3) − ψ(c)‖ ≈ 25: all fall back
    assert (rel != s[:, 2:4]).any(-1).all()  # ‖ψ(φ(s)) − ψ(φ(s) + c)‖ ≈ 0.7: a noisy pick in every row
    assert (rel - s[:, 2:4]).abs().max() < 0.5


def test_only_the_replanning_rows_get_a_new_subgoal():
    s = _states((2, 6), relative=False, seed=3)
    replan = torch.tensor([[1, 0, 0, 1, 0, 1], [0, 0, 1, 0, 0, 0]], dtype=torch.bool)[..., None]
    td = _td(s, replan)
    torch.manual_seed(6)
    _step(False).forward(td)
    torch.manual_seed(6)
    fresh = _step(False).propose(_td(s))
    out = td["subgoal"]
    torch.testing.assert_close(out[replan[..., 0]], fresh[replan[..., 0]])
    assert (out[~replan[..., 0]] == -7.0).all()
