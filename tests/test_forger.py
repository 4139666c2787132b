"""ForgER (Skrynnik et al. 2021): the decaying demo share and its fixed split, the forgetting, priorities written
back per buffer, the demo's segments, the importance-weighted TD loss, the BC terms on demo rows only, the Maze
run's imitation phase and its exact resume."""

import csv

import pytest
import torch
from conftest import TINY_MAZE, assert_one_line_error, maze_corridor_demo, run_cli, stop_run_at
from tensordict import TensorDict
from torch import nn

import hrlfd.recipes.hrl_discrete as maze
from hrlfd.cli import main
from hrlfd.data.demo import Demonstration, save_demo
from hrlfd.data.demonstration import DemoError
from hrlfd.data.forger import (
    DEMO_KEY,
    ForgERReplay,
    check_forger_demo,
    demo_segments,
    demo_share,
    prioritized_buffer,
)
from hrlfd.evaluate import evaluate
from hrlfd.losses.forger import ForgERControllerA2CLoss, ForgERManagerLoss, demo_rows_mse
from hrlfd.modules.networks import ScaledSquash, mlp
from hrlfd.registry import build_config

HIGH = torch.tensor([13.0, 17.0])


def _rows(n: int, start: float) -> TensorDict:
    return TensorDict({"x": start + torch.arange(n, dtype=torch.float32).unsqueeze(-1)}, batch_size=[n])


def _replay(decay: int = 10, min_share: float = 0.0, batch: int = 8) -> ForgERReplay:
    agent = prioritized_buffer(100, alpha=0.6, beta=0.4, eps=1e-3)
    demo = prioritized_buffer(10, alpha=0.6, beta=0.4, eps=1.0)
    agent.extend(_rows(20, 0.0))
    demo.extend(_rows(5, 100.0))
    return ForgERReplay(agent, demo, batch, decay, min_share)


def test_the_agent_share_grows_linearly_over_the_decay_episodes_and_stops_at_one_minus_the_floor():
    assert [demo_share(e, 50, 0.0) for e in (0, 10, 25, 50, 80)] == [0.0, 0.2, 0.5, 1.0, 1.0]
    assert [demo_share(e, 50, 0.25) for e in (0, 25, 50, 80)] == [0.0, 0.5, 0.75, 0.75]
    assert demo_share(0, 0, 0.1) == pytest.approx(0.9)  # no decay: the floor from the start
    with pytest.raises(ValueError, match="min_demo_share"):
        demo_share(0, 5, 1.5)


def test_a_batch_takes_floor_n_p_agent_rows_then_the_demo_rows_each_flagged():
    replay = _replay(decay=10)
    replay.add_episodes(3)  # p = 0.3: ⌊8 · 0.3⌋ = 2 agent rows, 6 demo rows
    assert replay.split() == (2, 6)
    batch = replay.sample()
    assert batch[DEMO_KEY].tolist() == [False] * 2 + [True] * 6
    assert (batch["x"][:2] < 100).all() and (batch["x"][2:] >= 100).all()
    assert "priority_weight" in batch.keys() and "index" in batch.keys()
    assert replay.split(agent_share=0.0) == (0, 8)


def test_the_demo_is_forgotten_when_the_share_reaches_one_and_kept_with_a_floor():
    replay = _replay(decay=4)
    replay.add_episodes(3)
    assert not replay.forgotten and len(replay.demo) == 5
    replay.add_episodes(1)
    assert replay.forgotten and len(replay.demo) == 0
    assert not replay.sample()[DEMO_KEY].any()
    kept = _replay(decay=4, min_share=0.25)
    kept.add_episodes(100)
    assert not kept.forgotten and kept.split() == (6, 2)
    restored = _replay(decay=4)
    restored.load_state_dict({"episodes": 4, "forgotten": True})
    assert len(restored.demo) == 0 and restored.episodes == 4


def test_priorities_go_back_to_the_buffer_each_row_came_from_with_its_epsilon():
    replay = _replay(decay=10)
    replay.add_episodes(5)
    batch = replay.sample()
    batch.set("td_error", torch.full((8,), 2.0))
    replay.update_priority(batch)
    is_demo = batch[DEMO_KEY]
    for rb, rows, eps in ((replay.agent, ~is_demo, 1e-3), (replay.demo, is_demo, 1.0)):
        tree = rb.sampler._sum_tree
        for i in batch["index"][rows].tolist():
            assert tree[i] == pytest.approx((2.0 + eps) ** 0.6, rel=1e-5)


def test_demo_segments_sum_the_rewards_and_end_at_the_final_state_when_given():
    states = torch.arange(7, dtype=torch.float32).reshape(7, 1).repeat(1, 2)
    subgoals = states + 10
    rewards = torch.tensor([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    rows = demo_segments(states, subgoals, rewards, 3)  # t = 0, 3; t = 6 has no stored end state
    assert rows["step"].reshape(-1).tolist() == [0, 3]
    assert rows["next", "reward"].reshape(-1).tolist() == [6.0, 15.0]
    assert rows["next", "observation"][:, 0].tolist() == [3.0, 6.0]
    assert rows["action"].tolist() == subgoals[[0, 3]].tolist()
    assert not rows["next", "terminated"].any()
    goal = torch.tensor([9.0, 9.0])
    closed = demo_segments(
        states, subgoals, rewards, 3, final_state=goal, terminal_at_end=True, reward_scale=0.5
    )
    assert closed["next", "reward"].reshape(-1).tolist() == [3.0, 7.5, 3.5]
    assert closed["next", "observation"][-1].tolist() == [9.0, 9.0]
    assert closed["next", "terminated"].reshape(-1).tolist() == [False, False, True]


def _manager(bc: float = 1.0) -> ForgERManagerLoss:
    torch.manual_seed(0)
    actor = ScaledSquash(mlp(2, 2, 16), torch.zeros(2), HIGH, "sigmoid")
    return ForgERManagerLoss(
        actor,
        [mlp(4, 1, 16), mlp(4, 1, 16)],
        adjacency_network=nn.Identity(),
        eta_adjacency=0.0,
        input_keys=["observation"],
        action_low=torch.zeros(2),
        action_high=HIGH,
        policy_noise=0.0,
        gamma=0.9,
        loss_function="l2",
        bc=bc,
    )


def _batch(n: int = 6) -> TensorDict:
    torch.manual_seed(1)
    return TensorDict(
        {
            "observation": torch.rand(n, 2) * 8,
            "action": torch.rand(n, 2) * 8,
            ("next", "observation"): torch.rand(n, 2) * 8,
            ("next", "reward"): torch.rand(n, 1),
            ("next", "terminated"): torch.zeros(n, 1, dtype=torch.bool),
            "priority_weight": torch.tensor([0.5, 1.0, 2.0, 0.25, 1.0, 3.0]),
            DEMO_KEY: torch.tensor([False, False, False, True, True, True]),
        },
        batch_size=[n],
    )


def test_the_critic_loss_is_weighted_by_the_importance_weights_and_returns_the_td_errors():
    loss_fn, td = _manager(), _batch()
    loss, meta = loss_fn.value_loss(td)
    with torch.no_grad():
        y = loss_fn.target_value(td, td["next", "reward"])
        x, a = td["observation"], td["action"]
        q1, q2 = loss_fn.critics[0](x, a), loss_fn.critics[1](x, a)
    per_sample = ((q1 - y) ** 2 + (q2 - y) ** 2).reshape(-1)
    assert loss.item() == pytest.approx((td["priority_weight"] * per_sample).mean().item(), rel=1e-5)
    torch.testing.assert_close(meta["td_error"], (q1 - y).abs().reshape(-1))
    unweighted, meta2 = loss_fn.value_loss(td.exclude("priority_weight"))
    assert "td_error" not in meta2 and unweighted.item() == pytest.approx(
        per_sample.mean().item() / 1, rel=1e-5
    )


def test_behaviour_cloning_acts_on_the_demo_rows_only():
    loss_fn, td = _manager(bc=2.0), _batch()
    with torch.no_grad():
        proposal = loss_fn.actor(td["observation"])
    plain, _ = _manager(bc=0.0).actor_loss(td)
    loss, meta = loss_fn.actor_loss(td)
    demo = td[DEMO_KEY]
    expected = 2.0 * ((proposal - td["action"]) ** 2).sum(-1)[demo].mean()
    assert meta["loss_bc"].item() == pytest.approx(expected.item(), rel=1e-5)
    assert (loss - plain).item() == pytest.approx(expected.item(), rel=1e-4)
    moved = td.clone()
    moved["action"][~demo] += 5.0  # what the agent's rows stored does not enter the BC term
    assert loss_fn.actor_loss(moved)[1]["loss_bc"].item() == pytest.approx(expected.item(), rel=1e-5)
    none = demo_rows_mse(proposal.requires_grad_(), td["action"], torch.zeros(6, dtype=torch.bool))
    assert none.item() == 0.0 and none.requires_grad


def test_the_a2c_controllers_imitation_term_is_the_cross_entropy_of_the_demo_actions():
    cfg = build_config("maze", ["algo=forger", "hidden=16"])
    agent = maze.make_agent(cfg, torch.device("cpu"))
    demo = maze_corridor_demo()
    losses = maze.make_losses(cfg, agent, demo, torch.device("cpu"))
    ctrl = losses.controller
    assert isinstance(ctrl, ForgERControllerA2CLoss) and isinstance(losses.manager, ForgERManagerLoss)
    with torch.no_grad():
        logits = agent.ctrl_net(demo.states, demo.absolute_subgoals())
    expected = -torch.log_softmax(logits, -1).gather(-1, demo.actions.unsqueeze(-1)).mean()
    assert ctrl.imitation_loss().item() == pytest.approx(cfg.forger_bc * expected.item(), rel=1e-5)
    ctrl.imitation_loss().backward()
    assert all(p.grad is not None for p in agent.ctrl_net.parameters())


def test_forger_refuses_a_demo_without_actions_in_one_line(tmp_path):
    path = save_demo(maze_corridor_demo(actions=None), tmp_path / "no_actions.pt")
    code, err = run_cli(["train", "maze", *TINY_MAZE, "algo=forger", f"demo={path}", "logger=none"])
    assert_one_line_error(code, err, "ForgER needs the demo's actions")


def test_forger_refuses_a_demo_without_env_rewards_where_they_cannot_be_recomputed():
    ant = Demonstration(
        states=torch.zeros(5, 30),
        subgoals=torch.zeros(5, 2),
        actions=torch.zeros(5, 8),
        env_id="hrlfd/AntMaze-v0",
    )
    with pytest.raises(DemoError, match="ForgER needs the per-step env rewards") as info:
        check_forger_demo(ant)
    assert "\n" not in str(info.value)
    check_forger_demo(Demonstration(**{**ant.__dict__, "rewards": torch.zeros(5)}))  # recorded: accepted


# ---------------------------------------------------------------------------------------------- runs
TINY = [*TINY_MAZE, "algo=forger", "demo=maze_q4", "logger=none", "forger_pretrain_updates=20"]


def _metrics(run_dir) -> list[dict[str, str]]:
    with open(run_dir / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def test_the_imitation_phase_alone_beats_a_random_policy(tmp_path):
    """80 frames of collection, no TD learning from them: what the first evaluation sees is what 400 demo-only
    updates taught both levels."""
    run_dir = tmp_path / "imitated"
    argv = ["train", "maze", "algo=forger", "demo=maze_q4", "frames=80", "adj_init_frames=0", "eval_every=80"]
    argv += ["eval_episodes=10", "hidden=64", "forger_pretrain_updates=400", "warmup_transitions=40"]
    argv += ["num_envs=4", "rollout_len=20", "ctrl_layout=batch", "logger=none", "progress=false"]
    assert main([*argv, f"run_dir={run_dir}"]) == 0
    imitated = float(_metrics(run_dir)[0]["eval_reward"])
    cfg = build_config("maze", ["algo=forger", "demo=maze_q4"])
    env = maze.make_env(cfg, 10, cfg.seed + 100)
    gen = torch.Generator().manual_seed(0)

    def uniform(td):
        td.set("subgoal", torch.rand(*td.batch_size, 2, generator=gen) * HIGH)
        return td.set("action", torch.randint(0, 4, td.batch_size, generator=gen))

    random_reward = evaluate(env, uniform, cfg.max_steps).reward
    assert imitated > random_reward + 2.0, (imitated, random_reward)


def test_a_forger_run_resumes_exactly_across_the_demo_share_and_the_forgetting(tmp_path, capsys, monkeypatch):
    # 4 episodes end at 1600 frames and 4 more at 2400: with E = 6 the stop at 1760 falls while the batches
    # still mix both buffers (p = 4/6), and the demo is forgotten after the resume
    extra = ["forger_decay_episodes=6", "checkpoint_every=400"]
    assert main(["train", "maze", *TINY, *extra, f"run_dir={tmp_path / 'ref'}"]) == 0
    ref = _metrics(tmp_path / "ref")
    shares = [float(r["demo_share"]) for r in ref if r["demo_share"]]
    assert shares[0] == 1.0 and 0 < shares[-1] < 1  # the imitation phase, then batches of both buffers
    run_dir = tmp_path / "run"
    with monkeypatch.context() as m:
        stop_run_at(m, maze.HRLDiscreteRecipe, 1760)
        assert main(["train", "maze", *TINY, *extra, f"run_dir={run_dir}"]) == 130
    capsys.readouterr()
    state = torch.load(run_dir / "checkpoint" / "state.pt", weights_only=True)
    assert state["forger"] == {"episodes": 4, "forgotten": False}
    assert main(["train", "--resume", str(run_dir)]) == 0
    assert _metrics(run_dir) == ref
    final = torch.load(run_dir / "checkpoint" / "state.pt", weights_only=True)
    assert final["forger"] == {"episodes": 8, "forgotten": True} and not final["buffers"]["demo_hl_buffer"]


@pytest.mark.parametrize("recipe", ["maze", "ant_maze"])
def test_rbrs_forger_is_rbrs_terms_under_forgers_replay(recipe):
    demo = "demo=maze_q4" if recipe == "maze" else "demo=/nonexistent/demo.pt"  # configs read no demo file
    cfg = build_config(recipe, ["algo=rbrs_forger", demo, "hidden=16", "device=cpu"])
    rbrs = build_config(recipe, ["algo=rbrs", demo, "hidden=16", "device=cpu"])
    terms = ("eta_adjacency", "eta_reachability", "shaping", "manager_shaping")
    assert [getattr(cfg, t) for t in terms] == [getattr(rbrs, t) for t in terms] == [20.0, 20.0, 1.0, 0.0]
    assert cfg.demo_replay and not rbrs.demo_replay and cfg.uses_demo
    if recipe == "maze":
        demo_ = maze.load_task_demo("maze_q4")
        losses = maze.make_losses(cfg, maze.make_agent(cfg, torch.device("cpu")), demo_, torch.device("cpu"))
        assert isinstance(losses.controller, ForgERControllerA2CLoss) and isinstance(
            losses.manager, ForgERManagerLoss
        )
        assert losses.manager.eta_adjacency == 20.0 and losses.manager.reachability is not None
        assert losses.controller.shaping == 1.0
