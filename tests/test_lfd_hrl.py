"""LfD-HRL (Brys et al. 2015 at both levels): the manager's potential over the demo's segment starts, its shaping in
the manager's TD target, its look-ahead term in the actor's objective, and the two presets."""

import pytest
import torch
from tensordict import TensorDict
from torch import nn

from hrlfd.data.demo import load_demo
from hrlfd.losses.lfd_hrl import LfDHRLManagerLoss, manager_loss_choice, manager_potential
from hrlfd.losses.manager import ManagerLoss
from hrlfd.modules.networks import ScaledSquash, mlp
from hrlfd.registry import build_config, recipe_module

HIGH = torch.tensor([13.0, 17.0])


def _losses(manager_shaping: float):
    """An LfD-HRL manager loss and a plain one with the same networks; Φ_h over a 3-row demo with k = 1."""
    torch.manual_seed(0)
    actor = ScaledSquash(mlp(2, 2, 16), torch.zeros(2), HIGH, "sigmoid")
    critics = [mlp(4, 1, 16), mlp(4, 1, 16)]
    demo_s = torch.tensor([[1.0, 1.0], [3.0, 4.0], [6.0, 8.0]])
    demo_g = torch.tensor([[3.0, 4.0], [6.0, 8.0], [9.0, 9.0]])
    phi = manager_potential(demo_s, demo_g, 1, sigma_s=2.0, sigma_g=3.0)
    kw = dict(
        adjacency_network=nn.Identity(),
        eta_adjacency=0.0,
        input_keys=["observation"],
        action_low=torch.zeros(2),
        action_high=HIGH,
        policy_noise=0.0,
        gamma=0.9,
        loss_function="l2",
    )
    lfd = LfDHRLManagerLoss(actor, critics, manager_potential=phi, manager_shaping=manager_shaping, **kw)
    plain = ManagerLoss(actor, critics, **kw)
    plain.critics_target.load_state_dict(lfd.critics_target.state_dict())
    plain.actor_target.load_state_dict(lfd.actor_target.state_dict())
    return lfd, plain, phi


def _batch(n: int = 8) -> TensorDict:
    torch.manual_seed(1)
    return TensorDict(
        {
            "observation": torch.rand(n, 2) * 8,
            "action": torch.rand(n, 2) * 8,
            ("next", "observation"): torch.rand(n, 2) * 8,
            ("next", "reward"): torch.rand(n, 1),
            ("next", "terminated"): torch.arange(n).reshape(n, 1) % 3 == 0,
        },
        batch_size=[n],
    )


def test_manager_potential_is_over_the_segment_starts_only():
    states = torch.arange(12.0).reshape(6, 2)
    subgoals = states + 1
    phi = manager_potential(states, subgoals, 3, sigma_s=1.0, sigma_g=1.0)
    at = phi(states, subgoals, None)
    torch.testing.assert_close(at[[0, 3]], torch.ones(2))  # rows 0 and k are demo pairs: Φ_h = 1
    assert (at[[1, 2, 4, 5]] < 1).all()
    with pytest.raises(ValueError, match="k must be"):
        manager_potential(states, subgoals, 0, sigma_s=1.0, sigma_g=1.0)


def test_the_td_target_gains_lambda_h_times_gamma_phi_next_minus_phi():
    lfd, plain, phi = _losses(2.0)
    td = _batch()
    _, meta = lfd.value_loss(td)
    _, base = plain.value_loss(td)
    with torch.no_grad():
        g_next = lfd.actor_target(td["next", "observation"])
        live = (~td["next", "terminated"]).float()
        phi_next = phi(td["next", "observation"], g_next, None).unsqueeze(-1)
        f = 0.9 * live * phi_next - phi(td["observation"], td["action"], None).unsqueeze(-1)
    torch.testing.assert_close(meta["target_value"], base["target_value"] + 2.0 * f.mean())
    torch.testing.assert_close(meta["manager_shaping_reward"], 2.0 * f.mean())


def test_without_manager_shaping_it_is_the_plain_manager_loss():
    lfd, plain, _ = _losses(0.0)
    td = _batch()
    torch.testing.assert_close(lfd.value_loss(td)[0], plain.value_loss(td)[0])
    torch.testing.assert_close(lfd.actor_loss(td)[0], plain.actor_loss(td)[0])


def test_the_actor_maximises_q_plus_lambda_h_phi_and_its_gradient_reaches_the_actor():
    lfd, plain, phi = _losses(3.0)
    td = _batch()
    loss, meta = lfd.actor_loss(td)
    with torch.no_grad():
        bonus = phi(td["observation"], lfd.actor(td["observation"]), None).mean()
    torch.testing.assert_close(loss, plain.actor_loss(td)[0] - 3.0 * bonus)
    torch.testing.assert_close(meta["manager_lookahead_potential"], bonus)
    loss.backward()
    assert all(p.grad is not None for p in lfd.actor.parameters())
    assert lfd.actor_objective(td, [td["observation"]], td["action"], q_weight=0)[0].item() == 0


def test_manager_shaping_needs_a_potential_and_a_non_negative_weight():
    with pytest.raises(ValueError, match="needs a demonstration potential"):
        _losses(1.0)[0].__class__(
            nn.Linear(2, 2),
            [nn.Linear(4, 1), nn.Linear(4, 1)],
            adjacency_network=nn.Identity(),
            manager_shaping=1.0,
        )
    assert manager_loss_choice(None, 1.0, 10, 1.0, 1.0) == (ManagerLoss, {})


@pytest.mark.parametrize("algo, eta_adjacency", [("lfd_hrl", 0.0), ("lfd_hrl_ac", 20.0)])
def test_the_presets_build_the_lfd_hrl_manager_on_the_maze(algo, eta_adjacency):
    cfg = build_config("maze", [f"algo={algo}", "demo=maze_q4", "hidden=16", "device=cpu"])
    assert (cfg.eta_adjacency, cfg.eta_reachability, cfg.shaping, cfg.manager_shaping) == (
        eta_adjacency,
        0.0,
        1.0,
        1.0,
    )
    recipe = recipe_module("maze")
    agent = recipe.make_agent(cfg, torch.device("cpu"))
    losses = recipe.make_losses(cfg, agent, load_demo("maze_q4"), torch.device("cpu"))
    assert isinstance(losses.manager, LfDHRLManagerLoss)
    assert len(losses.manager.manager_potential.demo_features) == -(-len(load_demo("maze_q4")) // cfg.k)


def test_the_manager_step_logs_the_manager_shaping_reward():
    from types import SimpleNamespace

    from hrlfd.training import manager_td3_step

    lfd, _, _ = _losses(2.0)
    opts = {
        "man_critic": torch.optim.Adam(lfd.critic_parameters(), lr=1e-3),
        "man_actor": torch.optim.Adam(lfd.actor_parameters(), lr=1e-3),
    }
    td = _batch()
    expected = lfd.manager_shaping_reward(td).mean().item()
    out = manager_td3_step(SimpleNamespace(manager=lfd), opts, td, 1.0, 0.005, "test")
    assert out["manager_shaping_reward"] == pytest.approx(expected)


def test_one_target_actor_forward_serves_the_manager_shaping_and_the_td_target():
    lfd, plain, _ = _losses(0.5)
    calls = []
    lfd.actor_target.register_forward_hook(lambda *args: calls.append(1))
    td = _batch()
    loss, _ = lfd.value_loss(td)
    assert len(calls) == 1
    shaped = lfd.manager_shaping_reward(td)  # its own forward: the same F_h
    shifted = td.clone()
    shifted["next", "reward"] = td["next", "reward"] + shaped
    torch.testing.assert_close(loss, plain.value_loss(shifted)[0])
