"""Meta-World door_open / drawer_open: the batched env's exact checkpoint, noisy-expert demos graded by measured
success speed, the continuous agent on the hand's xyz, and tiny runs of both recipes under both protocols (every
algo variant once; resume = uninterrupted)."""

import csv
import math
from pathlib import Path

import pytest
import torch
from conftest import TINY_METAWORLD, stop_run_at
from torchrl.envs import check_env_specs

import hrlfd.recipes.hrl_continuous as continuous
from hrlfd.data.ant_demos import hindsight_subgoals
from hrlfd.data.demo import DemoError, Demonstration, load_demo, save_demo, validate_demo
from hrlfd.data.metaworld_demos import METAWORLD_DEMO_ENV_IDS, make_demo, make_metaworld_demo
from hrlfd.envs.metaworld_batch import MetaWorldBatchEnv
from hrlfd.evaluate import evaluate_run
from hrlfd.registry import build_config
from hrlfd.run.directory import load_config

RECIPES = ("door_open", "drawer_open")


@pytest.fixture(autouse=True)
def _one_thread():
    torch.set_num_threads(1)


# ---------------------------------------------------------------------------------------------- batched env
def test_batch_env_specs_and_runtime_state_continues_exactly_through_resets():
    env = MetaWorldBatchEnv("drawer_open", 2, seed=0, max_episode_steps=7)  # resets inside the continued part
    check_env_specs(env)
    gen = torch.Generator().manual_seed(0)
    actions = [2 * torch.rand(2, 4, generator=gen) - 1 for _ in range(24)]

    def roll(e, td, acts):
        out = []
        for a in acts:
            nxt, td = e.step_and_maybe_reset(td.set("action", a))
            out.append(torch.cat([nxt["next", "observation"], nxt["next", "reward"]], -1))
        return torch.stack(out), td

    _, td = roll(env, env.reset(), actions[:10])
    state, carried = env.runtime_state(), td.clone()
    ref, _ = roll(env, td, actions[10:])
    other = MetaWorldBatchEnv("drawer_open", 2, seed=0, max_episode_steps=7)
    other.reset()
    other.load_runtime_state(state)
    torch.testing.assert_close(roll(other, carried.clone(), actions[10:])[0], ref, rtol=0, atol=0)
    fresh = MetaWorldBatchEnv("drawer_open", 2, seed=0, max_episode_steps=7)
    fresh.reset()
    assert not torch.equal(roll(fresh, carried.clone(), actions[10:])[0], ref)  # the check can fail
    with pytest.raises(ValueError, match="runtime state"):
        MetaWorldBatchEnv("drawer_open", 1, seed=0).load_runtime_state(state)


# ---------------------------------------------------------------------------------------------- demos
@pytest.fixture(scope="module")
def demos(tmp_path_factory) -> dict[str, Path]:
    """A quality-3 demo of each task, saved."""
    out = {}
    for task in RECIPES:
        demo = make_demo(task, 3, 0)
        out[task] = save_demo(demo, tmp_path_factory.mktemp("demo") / f"{task}_q3.pt")
    return out


@pytest.mark.parametrize("task", list(RECIPES))
def test_demo_validates_and_round_trips(task, demos):
    env_id = METAWORLD_DEMO_ENV_IDS[task]
    demo = load_demo(demos[task], env_id=env_id)
    m = demo.metadata
    assert demo.subgoal_kind == "relative" and demo.states.shape[1] == 39 and demo.subgoals.shape[1] == 3
    assert demo.actions.shape == (len(demo), 4) and demo.actions.abs().max() <= 1
    assert m["quality"] == 3 and m["steps"] == len(demo) and m["k"] == 5 and m["reached_goal"]
    assert 0 < m["success_rate"] <= 1 and m["mean_success_steps"] > 0
    # hand subgoals every k steps: g_t = hand(s_end of segment) − hand(s_t); s_T is not stored, the last segment's is
    full = torch.cat([demo.states, demo.states[-1:]])  # stand-in s_T for the rows before the last segment
    k, n = 5, len(demo)
    last_start = (n - 1) // k * k
    torch.testing.assert_close(
        demo.subgoals[:last_start], hindsight_subgoals(full, k, goal_dim=3)[:last_start]
    )
    torch.testing.assert_close(demo.subgoals[1], demo.states[5, :3] - demo.states[1, :3])
    again = make_demo(task, 3, 0)  # deterministic given the seed
    assert torch.equal(again.states, demo.states) and torch.equal(again.actions, demo.actions)
    bad = Demonstration(demo.states, demo.subgoals, demo.actions * 3, env_id, "relative", {})
    with pytest.raises(DemoError, match="outside ±1"):
        validate_demo(bad, "bad")
    bad = Demonstration(demo.states, demo.subgoals[:, :2], demo.actions, env_id, "relative", {})
    with pytest.raises(DemoError, match="3 dims"):
        validate_demo(bad, "bad")


@pytest.mark.parametrize("task", list(RECIPES))
def test_demo_rewards_are_the_envs_and_sum_to_the_return(task, demos):
    """r_t is Meta-World's reward for a_t at s_t: replaying the actions in the demo's episode gives them back."""
    from hrlfd.envs.metaworld_env import make_metaworld_env

    demo = load_demo(demos[task], env_id=METAWORLD_DEMO_ENV_IDS[task])
    assert demo.rewards.shape == (len(demo),) and demo.rewards.dtype == torch.float32
    assert float(demo.rewards.double().sum()) == pytest.approx(demo.metadata["return"], rel=1e-6)
    env = make_metaworld_env(task, 0)._env
    for _ in range(demo.metadata["episode"] + 1):  # the episodes before the demo's pick the same variations
        obs, _ = env.reset()
    assert torch.equal(torch.from_numpy(obs), demo.states[0])
    replayed = [env.step(a)[1] for a in demo.actions.numpy()]
    env.close()
    assert torch.equal(torch.tensor(replayed, dtype=torch.float32), demo.rewards)


@pytest.mark.parametrize("task", list(RECIPES))
def test_higher_quality_is_not_slower_to_succeed(task):
    """Success speed = success rate / mean steps to success of the noisy expert, measured over 6 episodes."""
    speed = {}
    for q in (1, 3, 5):
        m = make_metaworld_demo(task, q, 0, eval_episodes=6).metadata
        speed[q] = m["success_speed"]
        assert m["noise"] >= 0 and 0 <= m["delay"] < 1
    assert speed[1] <= speed[3] <= speed[5], speed
    assert speed[1] < speed[5]  # the grading is not flat
    with pytest.raises(DemoError, match="quality"):
        make_demo(task, 7, 0)


@pytest.mark.parametrize("task", list(RECIPES))
def test_quality_one_is_a_suboptimal_demo(task):
    """Quality 1 is a suboptimal demo: an expert with noise whose measured success rate is ≤ 70 %."""
    m = make_demo(task, 1, 0).metadata
    assert 0 < m["success_rate"] <= 0.7, m["success_rate"]
    assert m["reached_goal"] and m["steps"] > 0


# ---------------------------------------------------------------------------------------------- the agent
def test_agent_on_hand_xyz_sees_the_full_state_and_fits_the_workspace():
    cfg = build_config("door_open", ["hidden=16", "device=cpu", "algo=hrac"])
    assert cfg.subgoal_scale == pytest.approx(0.05) and cfg.max_steps == 25 and cfg.eval_steps == 50
    assert cfg.man_noise == pytest.approx(0.03) and cfg.man_noise_clip == pytest.approx(
        0.0025
    )  # 0.6 σ, 0.05 σ
    hrac_noise = build_config("door_open", ["algo=hrac", "man_noise=0.005"])
    assert hrac_noise.man_noise == 0.005  # an explicit value wins over the derived one
    std = build_config("door_open", ["protocol=standard", "algo=hrac"])
    assert std.max_steps == std.eval_steps == 500
    agent = continuous.make_agent(cfg, torch.device("cpu"))
    s, g = torch.randn(6, 39), 0.05 * torch.rand(6, 3)
    a = agent.ctrl_actor(s, g)
    assert a.shape == (6, 4) and a.abs().max() <= 1
    moved = s.clone()
    moved[:, :3] += 0.1
    assert not torch.allclose(agent.ctrl_actor(moved, g), a)  # the controller sees the hand (nothing masked)
    sub = agent.manager(continuous.make_env(cfg, 1, 0).reset())["action"]
    assert sub.shape == (1, 3) and sub.abs().max() <= 0.05
    torch.testing.assert_close(agent.psi_goal(s[:, :3]), agent.psi(s[:, :3] / 0.02))  # ψ on 2 cm cells


def test_subgoals_enter_the_networks_divided_by_their_scale():
    """g/σ reaches the controller's actor and critics and the manager's critics (Meta-World); HRAC's Ant: raw g."""
    from hrlfd.modules.networks import ScaledInput

    cfg = build_config("door_open", ["hidden=16", "device=cpu", "algo=hrac"])
    agent = continuous.make_agent(cfg, torch.device("cpu"))
    s, g, a = torch.randn(6, 39), 0.05 * torch.rand(6, 3) - 0.025, torch.rand(6, 4)
    inner = agent.ctrl_actor.net
    assert isinstance(inner, ScaledInput)
    torch.testing.assert_close(agent.ctrl_actor(s, g), inner.net(s, g / 0.05))
    for critic in agent.ctrl_critics:
        torch.testing.assert_close(critic(s, g, a), critic.net.net(s, g / 0.05, a))
    for critic in agent.man_critics:
        torch.testing.assert_close(critic(s, g), critic.net(s, g / 0.05))
    ant = continuous.make_agent(build_config("ant_maze", ["hidden=16", "algo=hrac"]), torch.device("cpu"))
    nets = [ant.ctrl_actor, *ant.ctrl_critics, *ant.man_critics]
    assert not any(isinstance(m, ScaledInput) for net in nets for m in net.modules())


# ---------------------------------------------------------------------------------------------- recipes
TINY = TINY_METAWORLD
LOSSES = ("loss_controller_critic", "loss_controller_actor", "loss_manager_critic", "loss_manager_actor")


def rows(run_dir: Path, drop=("wall_s",)) -> list[dict[str, str]]:
    with open(run_dir / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(f)]


@pytest.mark.parametrize(
    ("task", "protocol", "algo"),
    [
        ("door_open", "paper", "rbrs"),
        ("door_open", "standard", "hrac"),
        ("drawer_open", "paper", "hrl_rs"),
        ("drawer_open", "standard", "hrl0"),
    ],
)
def test_smoke_both_tasks_both_protocols(tmp_path, demos, task, protocol, algo):
    extra = [f"demo={demos[task]}"] if algo in ("hrl_rs", "rbrs") else []
    if protocol == "standard":
        extra.append("eval_max_steps=100")  # a 500-step evaluation is the protocol; 100 keeps the test short
    cfg = build_config(
        task, [*TINY, f"run_dir={tmp_path / 'run'}", f"protocol={protocol}", f"algo={algo}", *extra]
    )
    run_dir = continuous.train(cfg)
    got = rows(run_dir)
    assert [int(r["frames"]) for r in got] == [75, 150]
    for r in got:
        for name in (*LOSSES, "eval_reward"):
            assert math.isfinite(float(r[name])), (name, r[name])
        assert 0.0 <= float(r["eval_success"]) <= 1.0
        assert int(r["hl_buffer"]) > 0 and int(r["ll_buffer"]) > 0
        assert float(r["eval_steps"]) <= cfg.eval_steps
        succ_steps = float(r["eval_success_steps"])  # successful episodes only: none longer than all
        assert math.isnan(succ_steps) == (float(r["eval_success"]) == 0), r
        assert math.isnan(succ_steps) or 1 <= succ_steps <= float(r["eval_steps"])
    if algo in ("hrl_rs", "rbrs"):
        assert min(float(r["demo_potential"]) for r in got) > 0
    assert (run_dir / "curve.png").is_file()
    res = evaluate_run(continuous, run_dir, episodes=2)
    assert 0.0 <= res["eval_success"] <= 1.0


def test_drawer_open_resume_equals_uninterrupted(tmp_path, monkeypatch, demos):
    """Stopped at frame 90 (batches of 15): mid-episode (the paper's 25 steps), between two evaluations."""
    extra = ["algo=rbrs", f"demo={demos['drawer_open']}", "rollout_len=15"]

    def cfg(run_dir, *more):
        return build_config("drawer_open", [*TINY, f"run_dir={run_dir}", *extra, *more])

    reference = continuous.train(cfg(tmp_path / "ref"))
    run_dir = tmp_path / "run"
    with monkeypatch.context() as m:
        stop_run_at(m, continuous.HRLContinuousRecipe, 90)
        with pytest.raises(KeyboardInterrupt, match="at frame 90"):
            continuous.train(cfg(run_dir))
    assert [int(r["frames"]) for r in rows(run_dir)] == [75]
    saved = load_config(run_dir)
    saved["run_dir"] = str(run_dir)
    assert continuous.train(build_config("drawer_open", saved), resume=True) == run_dir
    assert rows(run_dir) == rows(reference)
    other = continuous.train(cfg(tmp_path / "other", "seed=1"))
    assert rows(other) != rows(reference)


def test_drawer_open_forger_mixes_the_demo_into_both_levels_and_resumes_exactly(tmp_path, monkeypatch, demos):
    """ForgER on a continuous task: the imitation phase, batches of both buffers at both levels whose demo share
    falls over 4 episodes (25 steps each) past learning_starts, BC on the demo rows; stopped at frame 90."""
    extra = ["algo=forger", f"demo={demos['drawer_open']}", "rollout_len=15", "forger_pretrain_updates=5"]
    extra.append("forger_decay_episodes=4")

    def cfg(run_dir):
        return build_config("drawer_open", [*TINY, f"run_dir={run_dir}", *extra])

    reference = continuous.train(cfg(tmp_path / "ref"))
    got = rows(reference)
    for level in ("demo_share", "demo_share_controller"):
        shares = [float(r[level]) for r in got]
        assert shares[0] > shares[-1] >= 0, (level, shares)
    assert float(got[0]["loss_controller_bc"]) > 0 and float(got[0]["loss_manager_bc"]) > 0
    run_dir = tmp_path / "run"
    with monkeypatch.context() as m:
        stop_run_at(m, continuous.HRLContinuousRecipe, 90)
        with pytest.raises(KeyboardInterrupt, match="at frame 90"):
            continuous.train(cfg(run_dir))
    saved = load_config(run_dir)
    saved["run_dir"] = str(run_dir)
    assert continuous.train(build_config("drawer_open", saved), resume=True) == run_dir
    assert rows(run_dir) == rows(reference)


# ---------------------------------------------------------------------------------------------- videos
VIDEO_RUN = [
    "train",
    "door_open",
    "algo=hrac",
    *[o for o in TINY if not o.startswith(("frames=", "eval_every=", "logger="))],
    "frames=75",
    "eval_every=75",
    "video=true",
]


def _cli(args: list[str], **env: str):
    import os
    import subprocess
    import sys

    full = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY")} | env
    return subprocess.run(
        [sys.executable, "-m", "hrlfd.cli", *args], capture_output=True, text=True, env=full, timeout=600
    )


def test_evaluation_videos_reach_the_run_dir_and_wandb(tmp_path):
    """``video=true`` with MUJOCO_GL=egl: one GIF per evaluation, upright, mirrored into the offline W&B run."""
    from PIL import Image

    run_dir = tmp_path / "run"
    res = _cli([*VIDEO_RUN, "logger=wandb", f"run_dir={run_dir}"], MUJOCO_GL="egl", WANDB_MODE="offline")
    assert res.returncode == 0, res.stderr[-2000:]
    gifs = sorted((run_dir / "videos").glob("eval_*.gif"))
    assert [g.name for g in gifs] == ["eval_000000075.gif"]
    with Image.open(gifs[0]) as im:
        assert im.size == (320, 240) and 2 <= im.n_frames <= 51  # reset + ≤ 50 steps (repeats merged)
        frame = torch.tensor(list(im.convert("RGB").getdata()), dtype=torch.float32).reshape(240, 320, 3)
    assert frame.std() > 10  # a rendered scene, not a blank image
    assert list((run_dir / "wandb").glob("offline-run-*/files/media/videos/eval/*.gif"))


def test_video_without_an_offscreen_backend_is_one_line():
    res = _cli([*VIDEO_RUN, "logger=none", "run_dir=never"], MUJOCO_GL="glfw")
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.strip().splitlines() if "[torchrl][INFO]" not in ln]
    assert len(lines) == 1, lines
    last = lines[0]
    assert last.startswith("hrlfd: error: video=true needs offscreen rendering") and "MUJOCO_GL=egl" in last
    assert "glfw needs a display: neither DISPLAY nor WAYLAND_DISPLAY is set" in last  # answered before torch
    assert not Path("never").exists()


def test_a_backend_that_cannot_render_is_one_line(monkeypatch):
    """Whatever the offscreen backend raises (here EGL without a device) becomes the error's one line."""
    import mujoco

    from hrlfd.errors import HrlfdError
    from hrlfd.rendering import check_rendering

    def no_device(*args, **kwargs):
        raise RuntimeError("EGL: no EGL device found\nsecond line")

    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.setattr(mujoco, "Renderer", no_device)
    message = r"failed with MUJOCO_GL=egl \(EGL: no EGL device found\); set MUJOCO_GL=egl$"
    with pytest.raises(HrlfdError, match=message):
        check_rendering()


def test_standard_protocol_trains_psi_early_and_reaches_every_variation():
    std = build_config("drawer_open", ["protocol=standard", "algo=hrac"])
    assert std.adj_first_frames == 10_000 and std.adj_retrain_frames == 50_000
    assert std.m == 25 and not std.time_limit_terminal  # k + 20 cm of drawer x range in 1 cm steps
    assert build_config("door_open", ["protocol=standard", "algo=hrac"]).m == 15  # k + 10 cm
    paper = build_config("drawer_open", ["algo=hrac"])
    assert paper.adj_first_frames == 0 and paper.adj_retrain_frames == 2_500
    mine = build_config("drawer_open", ["protocol=standard", "algo=hrac", "m=10", "adj_first_frames=0"])
    assert mine.m == 10 and mine.adj_first_frames == 0  # explicit values win


def test_controller_critics_have_layer_norm_on_metaworld_only():
    from torch import nn

    from hrlfd.agents.continuous import make_agent

    def critic_norms(agent) -> int:
        return sum(isinstance(m, nn.LayerNorm) for c in agent.ctrl_critics for m in c.modules())

    mw = build_config("drawer_open", ["algo=hrac"])
    assert mw.ctrl_critic_layer_norm
    agent = make_agent(mw, torch.device("cpu"))
    assert critic_norms(agent) == 4  # 2 critics × 2 hidden layers
    assert not any(isinstance(m, nn.LayerNorm) for m in agent.ctrl_actor.modules())
    assert not any(isinstance(m, nn.LayerNorm) for c in agent.man_critics for m in c.modules())
    ant = build_config("ant_maze", ["algo=hrac"])
    assert critic_norms(make_agent(ant, torch.device("cpu"))) == 0  # HRAC's plain MLPs


def test_a_run_saved_by_an_earlier_version_is_refused_in_one_line(tmp_path, capsys):
    from conftest import assert_one_line_error

    from hrlfd.checkpoint import checkpoint_path, load_state
    from hrlfd.cli import main

    run_dir = tmp_path / "old"
    cfg = build_config("drawer_open", [*TINY, f"run_dir={run_dir}", "algo=hrac"])
    continuous.train(cfg)
    # what a version before the key saved: both saved configs without it
    config_yaml = run_dir / "config.yaml"
    lines = config_yaml.read_text().splitlines(keepends=True)
    config_yaml.write_text("".join(line for line in lines if not line.startswith("ctrl_critic_layer_norm")))
    state_file = checkpoint_path(run_dir) / "state.pt"
    state = load_state(state_file)  # weights_only=True
    del state["config"]["ctrl_critic_layer_norm"]
    torch.save(state, state_file)
    before = rows(run_dir)
    capsys.readouterr()
    for argv in (
        ["train", "--resume", str(run_dir), "frames=225"],
        ["eval", str(run_dir), "--episodes", "1"],
    ):
        code = main(argv)
        line = assert_one_line_error(code, capsys.readouterr().err, "saved by an earlier version")
        assert "ctrl_critic_layer_norm" in line
    assert rows(run_dir) == before  # nothing was trained or written
