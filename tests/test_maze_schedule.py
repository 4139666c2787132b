"""HRAC's discrete schedule, pinned: the manager actor's steps, the controller's per-episode updates, the evaluation
cadence in episodes; and the readings' config checks (time-outs in the manager's TD target:
``test_high_level_timeouts.py``)."""

import csv
from pathlib import Path

import pytest
from conftest import TINY_MAZE, stop_run_at

import hrlfd.recipes.hrl_discrete as maze
from hrlfd.cli import main
from hrlfd.config import parse_config
from hrlfd.errors import HrlfdError

ROOT = Path(__file__).resolve().parent.parent
#: ``hrac`` without a demo on TINY_MAZE with 20-step episodes, in its 4 × 20-step batches, and in HRAC's per-episode
#: layout with an evaluation every 8 training episodes: runs shared by the schedule tests (``shared_maze_run``)
BATCH_LAYOUT = ["logger=none", "algo=hrac", "demo=null", "max_steps=20"]
EPISODE_LAYOUT = [*BATCH_LAYOUT, "ctrl_layout=episode", "eval_every_episodes=8"]
#: rbrs with the reward-form, exact-distance reading over the demo states ahead of the agent
REWARD_READING = ["algo=rbrs", "demo=maze_q4", "reach_form=reward", "reach_distance=bfs", "reach_demo=ahead"]
#: that reading (m = 2) in HRAC's layout, 20-step episodes, an evaluation every 8 of them, a checkpoint every 400
#: frames: the episode layout's resume test and the reward form's training test read its run
EPISODE_READING = [
    "logger=none",
    *REWARD_READING,
    "m=2",
    "max_steps=20",
    "ctrl_layout=episode",
    "eval_every_episodes=8",
    "checkpoint_every=400",
]


def _state(run_dir: Path) -> dict:
    from hrlfd.checkpoint import load_state

    return load_state(run_dir / "checkpoint" / "state.pt")  # weights_only=True


def _adam_steps(opt_state: dict) -> int:
    steps = {int(s["step"]) for s in opt_state["state"].values()}
    assert len(steps) == 1
    return steps.pop()


def _frames(run_dir: Path) -> list[int]:
    with open(run_dir / "metrics.csv", newline="") as f:
        return [int(r["frames"]) for r in csv.DictReader(f)]


def test_defaults_are_hracs_schedule_and_the_papers_weights():
    cfg = parse_config(maze.Config, [])  # the values of configs/maze.yaml
    assert cfg.man_actor_schedule == "hrac" and cfg.man_actor_delay == 2
    assert cfg.man_timeout_terminal and cfg.ctrl_layout == "episode"
    assert cfg.frames_per_batch == cfg.num_envs * cfg.max_steps
    # the paper weighs the subgoal above the state in h: w/σ_g² > 1/σ_s²
    assert cfg.sim_subgoal_weight / cfg.sim_sigma_g**2 > 1 / cfg.sim_sigma_s**2
    assert cfg.demo_append_goal


def test_the_default_recipe_is_the_combination_measured_on_the_held_out_seeds():
    """``hrlfd train maze`` with no overrides is the held-out table's ``rbrs_forger_lead5`` entry, key for key, so
    that the README's figures for it describe what the first command trains; the lead it fills in is that
    variant's only (``reach_lead`` left null)."""
    import yaml

    from hrlfd.config import to_dict
    from hrlfd.registry import build_config

    spec = yaml.safe_load((ROOT / "benchmarks" / "configs" / "maze_heldout.yaml").read_text())
    default = build_config("maze", [])
    assert to_dict(default) == to_dict(build_config("maze", spec["rbrs_forger_lead5"]))
    assert (default.algo, default.reach_lead, default.forger_pretrain_updates) == ("rbrs_forger", 5, 1000)
    assert build_config("maze", ["algo=rbrs"]).reach_lead == 0
    assert build_config("maze", ["reach_demo=all"]).reach_lead == 0  # a lead shifts the ahead window only
    assert build_config("maze", ["algo=rbrs", "reach_lead=2"]).reach_lead == 2


@pytest.mark.parametrize("schedule", ["hrac", "td3"])
def test_manager_actor_steps_every_iteration_under_hracs_schedule(shared_maze_run, schedule):
    run_dir = shared_maze_run(*BATCH_LAYOUT, f"man_actor_schedule={schedule}")  # hrac: the batch layout's run
    state = _state(run_dir)
    n = state["n_man_updates"]
    assert n > 10
    actor, critic = (
        _adam_steps(state["optimizers"]["man_actor"]),
        _adam_steps(state["optimizers"]["man_critic"]),
    )
    assert critic == n
    assert actor == (n if schedule == "hrac" else n // 2)


def test_episode_layout_makes_one_controller_update_per_env_row(shared_maze_run):
    steps = {}
    for layout, overrides in (("batch", BATCH_LAYOUT), ("episode", EPISODE_LAYOUT)):
        state = _state(shared_maze_run(*overrides))
        steps[layout] = (_adam_steps(state["optimizers"]["controller"]), state["n_man_updates"])
    assert steps["batch"][0] > 3
    assert steps["episode"][0] == 4 * steps["batch"][0]  # 4 envs: one update per env's episode
    assert steps["episode"][1] == steps["batch"][1]  # the same manager iterations


def test_evaluation_every_n_training_episodes(shared_maze_run):
    # 4 envs × 20-step episodes = 4 episodes per 80-frame batch: an evaluation every 2 batches of the main phase
    frames = _frames(shared_maze_run(*EPISODE_LAYOUT))
    assert frames[:4] == [960, 1120, 1280, 1440]
    assert frames[-1] == 2400


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["reach_demo=nearest"], "unknown reach_demo 'nearest'"),
        (["reach_form=critic"], "unknown reach_form 'critic'"),
        (["ctrl_layout=row"], "unknown ctrl_layout 'row'"),
        (["man_actor_schedule=sac"], "unknown man_actor_schedule 'sac'"),
        (["reach_window=-1"], "reach_window must be ≥ 0"),
        (["ctrl_nstep=-2"], "ctrl_nstep must be ≥ 0"),
    ],
)
def test_bad_readings_are_one_line_errors(overrides, message):
    with pytest.raises(HrlfdError, match=message):
        parse_config(maze.Config, ["demo=maze_q4", *overrides])


def test_bfs_reward_reading_trains(shared_maze_run):
    # the uninterrupted run the episode layout's resume is held to
    run_dir = shared_maze_run(*EPISODE_READING)
    with open(run_dir / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    hinge = [float(r["reachability_hinge"]) for r in rows if r.get("reachability_hinge")]
    assert hinge and max(hinge) > 0  # the reward form logs its penalty from the critic's step


def test_the_episode_layout_resumes_as_if_never_stopped(tmp_path, capsys, monkeypatch, shared_maze_run):
    """HRAC's layout (the default) with 20-step episodes, HRAC's evaluation cadence and the reward-form reading:
    stopped in the main phase by a signal and resumed, the run's rows equal an uninterrupted run's."""

    def rows(run_dir):
        with open(run_dir / "metrics.csv", newline="") as f:
            return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]

    ref = shared_maze_run(*EPISODE_READING)
    with monkeypatch.context() as m:
        stop_run_at(m, maze.HRLDiscreteRecipe, 1520)
        assert main(["train", "maze", *TINY_MAZE, *EPISODE_READING, f"run_dir={tmp_path / 'run'}"]) == 130
    capsys.readouterr()
    assert main(["train", "--resume", str(tmp_path / "run")]) == 0
    assert rows(tmp_path / "run") == rows(ref)
    assert len(rows(ref)) >= 5


def test_reach_until_frames_drops_the_reachability_weight_from_that_frame_on(tmp_path, monkeypatch):
    seen: list[tuple[int, float]] = []
    iteration = maze.HRLDiscreteRecipe.manager_iteration

    def record(self, where, agent_share=None):
        seen.append((self.frames, self.losses.manager.eta_reachability))
        return iteration(self, where, agent_share)

    monkeypatch.setattr(maze.HRLDiscreteRecipe, "manager_iteration", record)
    reading = ["algo=rbrs", "demo=maze_q4", "reach_distance=bfs", "reach_until_frames=2000"]
    argv = ["train", "maze", *TINY_MAZE, "logger=none", *reading, f"run_dir={tmp_path / 'run'}"]
    assert main(argv) == 0
    before = {eta for frames, eta in seen if frames < 2000}
    after = {eta for frames, eta in seen if frames >= 2000}
    assert before == {20.0} and after == {0.0}
    cfg = parse_config(maze.Config, ["algo=rbrs", "reach_until_frames=0"])
    assert maze.reachability_weight(cfg, 10**9) == 20.0  # 0: the paper's η₁ throughout
