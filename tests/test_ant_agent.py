"""The continuous two-level agent: off-policy correction, controller shaping, x,y masking, Ant env checkpoints,
and tiny runs of the ``ant_maze`` / ``ant_gather`` recipes (every algo variant, resume = uninterrupted)."""

import csv
import math
from pathlib import Path

import pytest
import torch
from conftest import TINY_ANT, assert_one_line_error, run_cli, stop_run_at
from tensordict import TensorDict
from torch import nn

import hrlfd.recipes.hrl_continuous as continuous
from hrlfd.data.ant_demos import demo_from_trajectory, hindsight_subgoals, register_ant_validators
from hrlfd.data.demo import load_demo, save_demo
from hrlfd.envs.ant_batch import AntGatherBatchEnv, AntMazeBatchEnv
from hrlfd.envs.ant_gather import ANT_GATHER_ENV_ID
from hrlfd.envs.ant_maze import ANT_MAZE_ENV_ID
from hrlfd.errors import HrlfdError
from hrlfd.evaluate import evaluate_run, load_run_agent
from hrlfd.losses.controller_td3 import ControllerTD3Loss
from hrlfd.losses.td3 import GoalTD3Loss
from hrlfd.modules.correction import action_log_likelihood, off_policy_subgoal_correction, subgoal_candidates
from hrlfd.modules.masking import MaskedObservation
from hrlfd.modules.networks import ScaledSquash, mlp
from hrlfd.modules.similarity import SimilarityPotential
from hrlfd.registry import build_config
from hrlfd.run.directory import load_config


@pytest.fixture(autouse=True)
def _one_thread():
    torch.set_num_threads(1)


# ---------------------------------------------------------------------------------------------- correction
class LinearController(nn.Module):
    """π(s, g) = W g + 0·s: its actions identify the subgoal it was given."""

    def __init__(self, w: torch.Tensor) -> None:
        super().__init__()
        self.w = w

    def forward(self, s: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        return g @ self.w.T + 0 * s[..., :1]


def _segments(true_g: torch.Tensor, ctrl: LinearController, k: int = 10, obs_dim: int = 30, seed: int = 0):
    """Segments whose actions were produced by ``ctrl`` pursuing ``true_g`` along a random x,y path."""
    gen = torch.Generator().manual_seed(seed)
    b = true_g.shape[0]
    xy = torch.cumsum(torch.randn(b, k + 1, 2, generator=gen), dim=1)
    obs = torch.randn(b, k + 1, obs_dim, generator=gen)
    obs[..., :2] = xy
    goals = true_g[:, None] + xy[:, :1] - xy[:, :k]  # g_i = g* + φ(s_0) − φ(s_i)
    actions = ctrl(obs[:, :k], goals) + 0.01 * torch.randn(b, k, 8, generator=gen)
    return obs, actions


def test_correction_picks_the_candidate_that_explains_the_actions():
    torch.manual_seed(0)
    w = torch.randn(8, 2)
    ctrl = LinearController(w)
    true_g = torch.tensor([[3.0, -2.0], [-4.0, 5.0], [1.0, 1.0], [6.0, 0.5]])
    obs, actions = _segments(true_g, ctrl)
    length = torch.full((4, 1), 10)
    wrong = true_g + torch.tensor([5.0, -5.0])
    # rows 0, 1: the stored subgoal is stale, the segment ended where the controller was sent (Δ = g*);
    # rows 2, 3: the stored subgoal is the true one, the ant ended elsewhere (Δ ≠ g*)
    stored = torch.cat([wrong[:2], true_g[2:]])
    nxt = obs[:, -1].clone()
    nxt[:2, :2] = obs[:2, 0, :2] + true_g[:2]
    nxt[2:, :2] = obs[2:, 0, :2] + wrong[2:]
    chosen, idx = off_policy_subgoal_correction(ctrl, stored, obs, actions, length, nxt, n_samples=10)
    assert idx.tolist() == [1, 1, 0, 0]
    torch.testing.assert_close(chosen, true_g)


def test_correction_scores_match_a_per_row_loop_and_respect_length():
    torch.manual_seed(1)
    ctrl = LinearController(torch.randn(8, 2))
    true_g = torch.randn(5, 2) * 3
    obs, actions = _segments(true_g, ctrl, seed=1)
    length = torch.tensor([[10], [7], [3], [10], [1]])
    actions[1, 7:] = 99.0  # beyond the segment's end: must not count
    cand = subgoal_candidates(true_g, true_g + 1.0, n_samples=10, scale=10.0)
    assert cand.shape == (5, 12, 2)
    assert cand[:, 2:].abs().max() <= 10.0
    torch.testing.assert_close(cand[:, 0], true_g)
    scores = action_log_likelihood(ctrl, cand, obs, actions, length)
    for b in range(5):  # the reference: one row, one candidate, one step at a time
        for c in range(12):
            ref = 0.0
            for i in range(int(length[b])):
                g_i = cand[b, c] + obs[b, 0, :2] - obs[b, i, :2]
                ref -= 0.5 * (actions[b, i] - ctrl(obs[b, i], g_i)).square().sum()
            torch.testing.assert_close(scores[b, c], torch.as_tensor(ref), rtol=1e-5, atol=1e-4)
    assert (scores.argmax(-1) == 0).all()  # the true g was stored


def test_bfloat16_correction_ranks_like_float32():
    """The recipe's 300-wide controller at init, 256 segments of actions it took towards a hidden subgoal (σ = 1
    noise): bf16 scores within 3 % of float32, the same pick for ≥ 99 % of segments, any other pick a near-tie."""
    torch.manual_seed(0)
    cfg = build_config("ant_maze", ["algo=hrac", "device=cpu"])
    ctrl = continuous.make_agent(cfg, torch.device("cpu")).ctrl_actor
    b, k = 256, 10
    obs = torch.randn(b, k + 1, 30) * 2
    true_g = torch.rand(b, 2) * 20 - 10
    with torch.no_grad():
        goals = true_g[:, None] + obs[:, :1, :2] - obs[:, :k, :2]
        actions = (ctrl(obs[:, :k], goals) + torch.randn(b, k, 8)).clamp(-30, 30)
    cand = subgoal_candidates(true_g + 3 * torch.randn(b, 2), true_g, n_samples=10, scale=10.0)
    length = torch.full((b,), k)
    s32 = action_log_likelihood(ctrl, cand, obs, actions, length)
    s16 = action_log_likelihood(ctrl, cand, obs, actions, length, precision=torch.bfloat16)
    assert s16.dtype == torch.float32 and not torch.equal(s16, s32)  # it did run in bf16
    assert ((s32 - s16).abs() / s32.abs()).max() < 0.03
    pick32, pick16 = s32.argmax(-1), s16.argmax(-1)
    assert (pick32 == pick16).float().mean() >= 0.99
    gap = s32.max(-1).values - s32.gather(-1, pick16[:, None]).squeeze(-1)
    assert (gap <= 0.01 * s32.abs().mean()).all()


# ---------------------------------------------------------------------------------------------- controller loss
OBS, ACT = 30, 8


def _controller(shaping: float, potential, **kw) -> ControllerTD3Loss:
    torch.manual_seed(3)
    a_max = torch.full((ACT,), 30.0)
    actor = MaskedObservation(ScaledSquash(mlp(OBS + 2, ACT, 16), -a_max, a_max, "tanh"))
    critics = [MaskedObservation(mlp(OBS + 2 + ACT, 1, 16)) for _ in range(2)]
    return ControllerTD3Loss(
        actor,
        critics,
        potential=potential,
        shaping=shaping,
        action_low=-a_max,
        action_high=a_max,
        gamma=0.95,
        policy_noise=0.0,
        **kw,
    )


def _transitions(n: int = 64, seed: int = 4) -> TensorDict:
    gen = torch.Generator().manual_seed(seed)
    s = torch.randn(n, OBS, generator=gen)
    s2 = s + 0.3 * torch.randn(n, OBS, generator=gen)
    g = 2 * torch.randn(n, 2, generator=gen)
    g2 = s[:, :2] + g - s2[:, :2]
    term = torch.rand(n, 1, generator=gen) < 0.2
    return TensorDict(
        {
            "observation": s,
            "subgoal": g,
            "action": 30 * torch.rand(n, ACT, generator=gen) * 2 - 30,
            ("next", "observation"): s2,
            ("next", "subgoal"): g2,
            ("next", "intrinsic_reward"): -g2.norm(dim=-1, keepdim=True),
            ("next", "terminated"): term,
            ("next", "done"): term,
            ("next", "replan"): torch.rand(n, 1, generator=gen) < 0.3,
        },
        batch_size=[n],
    )


def _potential(with_actions: bool = True) -> SimilarityPotential:
    gen = torch.Generator().manual_seed(5)
    states = torch.randn(40, OBS, generator=gen)
    return SimilarityPotential(
        states,
        2 * torch.randn(40, 2, generator=gen),
        (60 * torch.rand(40, ACT, generator=gen) - 30) if with_actions else None,
        sigma_s=1.0,
        sigma_g=2.0,
        sigma_a=15.0,
    )


@pytest.mark.parametrize("with_actions", [True, False], ids=["kernel-on-actions", "demo-without-actions"])
def test_controller_shaping_is_lambda_times_gamma_phi_next_minus_phi(with_actions):
    td, lam, pot = _transitions(), 0.7, _potential(with_actions)
    loss = _controller(lam, pot)
    shaped, phi = loss.shaping_reward(td)
    s, g, a = td["observation"], td["subgoal"], td["action"]
    s2, g2 = td["next", "observation"], td["next", "subgoal"]
    a2 = loss.actor_target(s2, g2)
    phi_ref = pot(s, g, a if with_actions else None).unsqueeze(-1)
    phi2_ref = pot(s2, g2, a2 if with_actions else None).unsqueeze(-1)
    d = td["next", "terminated"].float()
    expected = lam * (0.95 * (1 - d) * phi2_ref - phi_ref)
    torch.testing.assert_close(shaped, expected)
    torch.testing.assert_close(phi, phi_ref)
    assert shaped.abs().max() > 1e-3  # the term is really there
    # ... and it is inside the TD target: y(λ) − y(0) = λF (no target noise)
    r = td["next", "intrinsic_reward"]
    plain = _controller(0.0, None)
    torch.testing.assert_close(loss.target_value(td, r + shaped) - plain.target_value(td, r), shaped)


def test_one_target_actor_forward_serves_the_shaping_and_the_td_target():
    td, pot = _transitions(), _potential(True)
    loss = _controller(0.7, pot, noise_clip=0.5)
    calls = []
    loss.actor_target.register_forward_hook(lambda *args: calls.append(1))
    loss.policy_noise = 0.2
    torch.manual_seed(0)
    shared, _ = loss.value_loss(td)
    assert len(calls) == 1
    # the same loss as computing π'(s̄', g') separately for F^D and for y (same noise draw)
    shaped, _ = loss.shaping_reward(td)
    torch.manual_seed(0)
    y = loss.target_value(td, td["next", "intrinsic_reward"] + shaped)
    q1, q2 = (c(td["observation"], td["subgoal"], td["action"]) for c in loss.critics)
    expected = loss.distance(q1, y) + loss.distance(q2, y)
    torch.testing.assert_close(shared, expected)


def test_controller_without_shaping_is_plain_td3():
    td = _transitions()
    off = _controller(0.0, _potential())  # λ = 0 with a demo: no shaping at all
    shaped, _ = off.shaping_reward(td)
    assert torch.count_nonzero(shaped) == 0
    torch.manual_seed(3)
    a_max = torch.full((ACT,), 30.0)
    actor = MaskedObservation(ScaledSquash(mlp(OBS + 2, ACT, 16), -a_max, a_max, "tanh"))
    critics = [MaskedObservation(mlp(OBS + 2 + ACT, 1, 16)) for _ in range(2)]
    base = GoalTD3Loss(
        actor,
        critics,
        input_keys=["observation", "subgoal"],
        action_low=-a_max,
        action_high=a_max,
        gamma=0.95,
        policy_noise=0.0,
    )
    base.set_keys(reward="intrinsic_reward")
    torch.testing.assert_close(off.value_loss(td)[0], base.value_loss(td)[0])
    torch.testing.assert_close(off.actor_loss(td)[0], base.actor_loss(td)[0])


def test_inner_dones_stop_bootstrapping_at_segment_ends():
    td = _transitions()
    inner = _controller(0.0, None, inner_dones=True)
    plain = _controller(0.0, None)
    r = td["next", "intrinsic_reward"]
    stop = (td["next", "terminated"] | td["next", "replan"]).squeeze(-1)
    y_in, y = inner.target_value(td, r), plain.target_value(td, r)
    torch.testing.assert_close(y_in[stop], r[stop])
    torch.testing.assert_close(y_in[~stop], y[~stop])
    assert not torch.allclose(y[stop], r[stop])


def test_controller_is_blind_to_x_y():
    cfg = build_config("ant_maze", ["hidden=16", "device=cpu", "algo=hrac"])
    agent = continuous.make_agent(cfg, torch.device("cpu"))
    s, g = torch.randn(6, 30), torch.randn(6, 2)
    moved = s.clone()
    moved[:, :2] += 100.0
    a = agent.ctrl_actor(s, g)
    torch.testing.assert_close(agent.ctrl_actor(moved, g), a)
    torch.testing.assert_close(agent.ctrl_critics[0](moved, g, a), agent.ctrl_critics[0](s, g, a))
    other = s.clone()
    other[:, 2] += 1.0  # z is seen
    assert not torch.allclose(agent.ctrl_actor(other, g), a)
    assert a.abs().max() <= 30.0
    # the manager does see x, y
    td = TensorDict({"observation": s, "desired_goal": torch.zeros(6, 2)}, [6])
    td2 = TensorDict({"observation": moved, "desired_goal": torch.zeros(6, 2)}, [6])
    assert not torch.allclose(agent.manager(td)["action"], agent.manager(td2)["action"])


# ---------------------------------------------------------------------------------------------- env checkpoint
@pytest.mark.parametrize("cls", [AntMazeBatchEnv, AntGatherBatchEnv], ids=["maze", "gather"])
def test_ant_runtime_state_continues_exactly_through_resets(cls):
    gen = torch.Generator().manual_seed(0)
    actions = [60 * torch.rand(2, 8, generator=gen) - 30 for _ in range(24)]

    def roll(env, td, acts):
        out = []
        for a in acts:
            nxt, td = env.step_and_maybe_reset(td.set("action", a))
            out.append(nxt["next", "observation"])
        return torch.stack(out), td

    env = cls(2, seed=0, nthread=1, max_episode_steps=7)  # resets inside the continued part
    _, td = roll(env, env.reset(), actions[:10])
    state, carried = env.runtime_state(), td.clone()
    ref, _ = roll(env, td, actions[10:])
    other = cls(2, seed=9, nthread=1, max_episode_steps=7)
    other.reset()
    other.load_runtime_state(state)
    torch.testing.assert_close(roll(other, carried.clone(), actions[10:])[0], ref, rtol=0, atol=0)
    fresh = cls(2, seed=9, nthread=1, max_episode_steps=7)
    fresh.reset()
    assert not torch.equal(roll(fresh, carried.clone(), actions[10:])[0], ref)  # the check can fail


# ---------------------------------------------------------------------------------------------- demos
def test_hindsight_subgoals_follow_the_goal_transition():
    states = torch.randn(24, 30)
    g = hindsight_subgoals(states, k=10)
    assert g.shape == (23, 2)
    torch.testing.assert_close(g[0], states[10, :2] - states[0, :2])
    torch.testing.assert_close(g[3], states[10, :2] - states[3, :2])  # h carries it through the segment
    torch.testing.assert_close(g[21], states[23, :2] - states[21, :2])  # the short last segment
    for t in range(9):  # h(s, g, s') = φ(s) + g − φ(s') inside a segment
        torch.testing.assert_close(g[t + 1], states[t, :2] + g[t] - states[t + 1, :2])


def test_authors_ant_import_realigns_post_transition_subgoals(tmp_path):
    import numpy as np

    from hrlfd.data.ant_demos import import_authors_ant

    rng = np.random.default_rng(0)
    states = rng.normal(size=(25, 30))
    used = rng.normal(size=(25, 2))  # g_t, the subgoal the controller acted on
    post = (
        states[:, :2] + used - np.roll(states[:, :2], -1, axis=0)
    )  # what the authors saved: h(s_t, g_t, s_t+1)
    actions = rng.uniform(-30, 30, size=(25, 8)).astype(np.float32)
    for name, arr in (("s", states), ("g", post), ("a", actions)):
        np.save(tmp_path / f"{name}.npy", arr)
    demo = import_authors_ant(tmp_path / "s.npy", tmp_path / "g.npy", tmp_path / "a.npy", ANT_MAZE_ENV_ID)
    assert len(demo) == 24 and demo.subgoal_kind == "relative"
    torch.testing.assert_close(demo.subgoals, torch.tensor(used[:-1], dtype=torch.float32))
    torch.testing.assert_close(demo.actions, torch.tensor(actions[:-1]))
    np.save(tmp_path / "bad.npy", actions * 2)  # outside ±30
    with pytest.raises(ValueError, match="outside"):
        import_authors_ant(tmp_path / "s.npy", tmp_path / "g.npy", tmp_path / "bad.npy", ANT_MAZE_ENV_ID)


@pytest.fixture(scope="module")
def maze_demo(tmp_path_factory) -> Path:
    """A short (suboptimal) demo of the Ant Maze: a recorded trajectory with hindsight subgoals."""
    from torchrl.envs.utils import step_mdp

    env = AntMazeBatchEnv(1, seed=123, nthread=1)
    td = env.reset()
    gen = torch.Generator().manual_seed(123)
    states, actions = [td["observation"][0]], []
    for _ in range(40):
        a = 60 * torch.rand(1, 8, generator=gen) - 30
        td = step_mdp(env.step(td.set("action", a)))
        states.append(td["observation"][0])
        actions.append(a[0])
    demo = demo_from_trajectory(torch.stack(states), torch.stack(actions), ANT_MAZE_ENV_ID, k=10)
    path = tmp_path_factory.mktemp("demo") / "ant_maze_demo.pt"
    save_demo(demo, path)
    register_ant_validators()
    assert len(load_demo(path, env_id=ANT_MAZE_ENV_ID)) == 40
    return path


# ---------------------------------------------------------------------------------------------- recipes
TINY = TINY_ANT
LOSSES = ("loss_controller_critic", "loss_controller_actor", "loss_manager_critic", "loss_manager_actor")


def rows(run_dir: Path, drop=("wall_s",)) -> list[dict[str, str]]:
    with open(run_dir / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(f)]


def _cfg(name: str, run_dir: Path, *extra: str):
    return build_config(name, [*TINY, f"run_dir={run_dir}", *extra])


@pytest.mark.parametrize("algo", ["hrl0", "hrac", "hrl_rs", "rbrs"])
def test_ant_maze_smoke_every_variant(tmp_path, maze_demo, algo):
    demo = [f"demo={maze_demo}"] if algo in ("hrl_rs", "rbrs") else []
    run_dir = continuous.train(_cfg("ant_maze", tmp_path / "run", f"algo={algo}", *demo))
    got = rows(run_dir)
    assert [int(r["frames"]) for r in got] == [200, 400]
    for r in got:
        for name in (*LOSSES, "eval_reward"):
            assert math.isfinite(float(r[name])), (name, r[name])
        assert float(r["eval_success"]) in (0.0, 0.5, 1.0)
        assert int(r["hl_buffer"]) > 0 and int(r["ll_buffer"]) > 0
        assert 0.0 < float(r["subgoal_miss"]) < 30.0  # ±10 subgoals: a miss beyond 30 units would be a bug
    potential = [float(r["demo_potential"]) for r in got]
    if algo in ("hrl_rs", "rbrs"):
        assert min(potential) > 0 and (run_dir / "demo.pt").is_file()
    else:
        assert potential == [0.0, 0.0] and not (run_dir / "demo.pt").exists()
    assert (run_dir / "system.csv").is_file() and (run_dir / "curve.png").is_file()
    res = evaluate_run(continuous, run_dir, episodes=2)
    assert set(res) >= {"eval_reward", "eval_success"} and math.isfinite(res["eval_reward"])


def test_ant_gather_smoke_through_the_cli(tmp_path, capsys):
    from hrlfd import cli

    run_dir = tmp_path / "run"
    assert cli.main(["train", "ant_gather", *TINY, f"run_dir={run_dir}", "algo=hrac"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == f"run_dir: {run_dir}"
    got = rows(run_dir)
    assert [int(r["frames"]) for r in got] == [200, 400]
    assert all(math.isfinite(float(r[n])) for r in got for n in LOSSES)
    for col in ("eval_success", "eval_success_steps"):  # Gather's metric is the return
        assert all(math.isnan(float(r[col] or "nan")) for r in got), col
    cfg, agent = load_run_agent(continuous, run_dir)
    assert cfg.inner_dones and cfg.man_rew_scale == 1.0 and agent.manager.in_keys == ["observation"]
    assert cli.main(["eval", str(run_dir), "--episodes", "2"]) == 0
    assert "eval_reward:" in capsys.readouterr().out
    # Gather has no goal: extraction takes the episode of median return, recorded whole
    assert cli.main(["demo", "extract", str(run_dir), "episodes=2", "pick=best"]) == 0
    demo = load_demo(run_dir / "demo_best.pt", env_id=ANT_GATHER_ENV_ID)
    assert demo.states.shape == (60, 50) and demo.actions.shape == (60, 8)  # max_steps=60, no early end
    assert demo.subgoal_kind == "relative" and demo.metadata["success_rate"] is None


def test_ant_maze_resume_equals_uninterrupted(tmp_path, monkeypatch, maze_demo):
    """Stopped at frame 300 (batches of 2 × 25 frames): mid-episode, mid-segment, between two evaluations."""
    extra = ["algo=rbrs", f"demo={maze_demo}", "rollout_len=25"]
    reference = continuous.train(_cfg("ant_maze", tmp_path / "ref", *extra))
    run_dir = tmp_path / "run"
    with monkeypatch.context() as m:
        stop_run_at(m, continuous.HRLContinuousRecipe, 300)
        with pytest.raises(KeyboardInterrupt, match="at frame 300"):
            continuous.train(_cfg("ant_maze", run_dir, *extra))
    assert [int(r["frames"]) for r in rows(run_dir)] == [200]
    saved = load_config(run_dir)  # as ``hrlfd train --resume`` does
    saved["run_dir"] = str(run_dir)
    assert continuous.train(build_config("ant_maze", saved), resume=True) == run_dir
    assert rows(run_dir) == rows(reference)  # no duplicate, no missing row, same losses
    other = continuous.train(_cfg("ant_maze", tmp_path / "other", *extra, "seed=1"))
    assert rows(other) != rows(reference)  # the comparison can fail


def test_multiprocess_collection_ships_both_levels_weights(tmp_path):
    """Two worker processes: after update_policy_weights_ every worker's manager, controller and manager mode
    are the trainer's (a constant subgoal and a constant action that only the new weights produce)."""
    import functools

    from tensordict.nn import TensorDictSequential

    cfg = _cfg("ant_maze", tmp_path / "unused", "num_workers=2", "rollout_len=10", "algo=hrac")
    agent = continuous.make_agent(cfg, torch.device("cpu"))
    policy = TensorDictSequential(agent.gate, agent.controller)  # no action noise: outputs are exact
    env_fn = functools.partial(continuous.make_env, cfg, cfg.num_envs, cfg.seed)
    collector = continuous.make_collector(cfg, env_fn, policy, 400, torch.device("cpu"), cfg.seed)
    try:
        it = iter(collector)
        first = next(it)
        assert first.shape == (2, cfg.num_envs, 10)
        assert not torch.equal(first["observation"][0], first["observation"][1])  # distinct worker seeds
        with torch.no_grad():
            for net, value in ((agent.manager.module.net, 0.5), (agent.ctrl_actor.net.net, -0.25)):
                last = [m for m in net.modules() if isinstance(m, nn.Linear)][-1]
                last.weight.zero_()
                last.bias.fill_(value)
        agent.gate.set_mode("deterministic")
        collector.update_policy_weights_()
        batch = next(it)
        # at the next proposal every worker's manager outputs scale·tanh(0.5), its controller 30·tanh(−0.25)
        replan = batch["subgoal_step"].squeeze(-1) == 0
        assert replan.any()
        expected = cfg.subgoal_scale * math.tanh(0.5)
        torch.testing.assert_close(
            batch["subgoal"][replan], torch.full_like(batch["subgoal"][replan], expected)
        )
        a = batch["action"][:, :, 1:]  # after the first step all actions come from the new controller
        torch.testing.assert_close(a, torch.full_like(a, 30 * math.tanh(-0.25)))
    finally:
        collector.shutdown()


def test_ant_maze_trains_with_two_collector_workers(tmp_path):
    run_dir = continuous.train(
        _cfg("ant_maze", tmp_path / "run", "num_workers=2", "rollout_len=25", "algo=hrac")
    )
    got = rows(run_dir)
    assert [int(r["frames"]) for r in got] == [200, 400]
    assert all(math.isfinite(float(r[n])) for r in got for n in LOSSES)
    assert int(got[-1]["hl_buffer"]) > 0 and int(got[-1]["ll_buffer"]) == 400


def test_segment_end_miss_reads_the_closing_steps_only():
    """−r^l / scale where ``("next", "replan")`` closes a segment; other steps are left out."""
    reward = -torch.tensor([[[4.0], [2.0], [1.0], [6.0]], [[3.0], [5.0], [0.5], [8.0]]])
    replan = torch.tensor([[[False], [True], [False], [True]], [[False], [False], [False], [True]]])
    batch = TensorDict({"next": {"intrinsic_reward": reward, "replan": replan}}, batch_size=[2, 4])
    assert continuous.segment_end_miss(batch, scale=2.0).tolist() == [1.0, 3.0, 4.0]


def test_adjacency_rounds_follow_the_buffer_and_one_optional_early_round():
    hrac = build_config("ant_maze", ["algo=hrac"])
    due = continuous.adjacency_round_due
    assert hrac.adj_first_frames == 0  # HRAC: the first round when the 50k-state buffer is full
    assert not due(hrac, 9_800, 10_000, 10_000) and due(hrac, 49_800, 50_000, 50_000)
    early = build_config("ant_maze", ["algo=hrac", "adj_first_frames=10000"])
    assert due(early, 9_800, 10_000, 10_000) and due(early, 9_999, 10_199, 10_199)
    assert not due(early, 10_000, 10_200, 200)  # once: the count restarts at the early round
    assert due(early, 59_800, 60_000, 50_000)
    with pytest.raises(HrlfdError, match="adj_first_frames"):
        build_config("ant_maze", ["algo=hrac", "adj_first_frames=-1"])


def test_a_checkpoint_without_stored_potentials_is_refused_in_one_line(tmp_path, monkeypatch, maze_demo):
    """A checkpoint whose controller rows lack Φ(s_t, g_t, a_t) (as a version that computed Φ at every sample saved
    them) is refused at resume in one line, not resumed with the zeros the storage would give the missing key."""
    from hrlfd.losses.controller_td3 import ControllerTD3Loss

    extra = ["algo=rbrs", f"demo={maze_demo}", "rollout_len=25"]
    run_dir = tmp_path / "run"
    with monkeypatch.context() as m:
        m.setattr(ControllerTD3Loss, "store_potential", lambda self, rows: rows)  # nothing stored
        stop_run_at(m, continuous.HRLContinuousRecipe, 300)
        with pytest.raises(KeyboardInterrupt, match="at frame 300"):
            continuous.train(_cfg("ant_maze", run_dir, *extra))
    before = (run_dir / "metrics.csv").read_bytes()
    code, err = run_cli(["train", "--resume", str(run_dir)])
    assert_one_line_error(code, err, "was saved by an earlier version of hrlfd")
    assert "stored similarity potential" in err and (run_dir / "metrics.csv").read_bytes() == before
