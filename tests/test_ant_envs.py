"""The HIRO/HRAC Ant Maze and Ant Gather: model facts, geometry, observation layout, rewards, sensors, batching."""

import math
import os
import warnings

import gymnasium
import mujoco
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from torchrl.data import Unbounded
from torchrl.envs import GymEnv
from torchrl.envs.libs.gym import default_info_dict_reader
from torchrl.envs.utils import check_env_specs

from hrlfd.envs import ant_model
from hrlfd.envs.ant_batch import AntGatherBatchEnv, AntMazeBatchEnv
from hrlfd.envs.ant_gather import ANT_GATHER_ENV_ID, AntGatherEnv
from hrlfd.envs.ant_maze import ANT_MAZE_ENV_ID, AntMazeEnv
from hrlfd.envs.ant_registration import register_ant_envs

ZERO = np.zeros(8)


def _place(env, xy=(0.0, 0.0), yaw=0.0, qvel_xy=(0.0, 0.0)):
    """Put the ant upright at ``xy`` with heading ``yaw``, joints at 0, at rest but for a planar velocity."""
    qpos = env.init_qpos.copy()
    qpos[:2] = xy
    qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    qvel = np.zeros(env.model.nv)
    qvel[:2] = qvel_xy
    env.set_state(qpos, qvel)


# ---------------------------------------------------------------------------------------------------------------
# the ant model


def test_ant_is_gymnasium_ant_xml_with_the_hiro_overrides():
    """Body, geom, joint and actuator arrays equal gymnasium's ant.xml after HIRO's edits (dt, solref/imp, ±30)."""
    with warnings.catch_warnings():  # dm_control's renderer probe warns when there is no X11 display
        warnings.simplefilter("ignore")
        from dm_control import mjcf

    ref = mjcf.from_path(os.path.join(os.path.dirname(gymnasium.__file__), "envs/mujoco/assets/ant.xml"))
    ref.option.timestep = 0.02
    ref.default.geom.solref, ref.default.geom.solimp = [0.02, 1], [0.8, 0.8, 0.01]
    for motor in ref.actuator.all_children():
        motor.gear, motor.ctrlrange = [1], [-30, 30]
    ref_model = mujoco.MjModel.from_xml_string(ref.to_xml_string())
    ours = ant_model.ant_arena_model()
    fields = [
        *("body_pos", "body_quat", "body_parentid", "body_mass", "body_inertia", "body_ipos"),
        *("geom_type", "geom_bodyid", "geom_size", "geom_pos", "geom_quat", "geom_friction", "geom_margin"),
        *("geom_contype", "geom_conaffinity", "geom_condim", "geom_solref", "geom_solimp"),
        *("jnt_type", "jnt_axis", "jnt_range", "jnt_limited", "jnt_qposadr", "dof_armature", "dof_damping"),
        *("actuator_trnid", "actuator_gear", "actuator_ctrlrange", "actuator_ctrllimited", "qpos0"),
    ]
    for field in fields:
        np.testing.assert_allclose(getattr(ours, field), getattr(ref_model, field), atol=1e-12, err_msg=field)
    assert ours.opt.timestep == 0.02 and ours.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert (ours.nq, ours.nv, ours.nu) == (15, 14, 8)
    np.testing.assert_array_equal(ours.actuator_gear[:, 0], 1.0)
    np.testing.assert_array_equal(ours.actuator_ctrlrange, np.tile([-30.0, 30.0], (8, 1)))
    np.testing.assert_allclose(ours.dof_armature, [0] * 6 + [1] * 8)
    np.testing.assert_allclose(ours.dof_damping, [0] * 6 + [1] * 8)
    np.testing.assert_allclose(np.degrees(ours.jnt_range[1:3]), [[-30, 30], [30, 70]])
    names = [mujoco.mj_id2name(ours, mujoco.mjtObj.mjOBJ_JOINT, j) for j in ours.actuator_trnid[:, 0]]
    assert names == ["hip_4", "ankle_4", "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3"]
    np.testing.assert_allclose(ours.qpos0[:7], [0, 0, 0.75, 1, 0, 0, 0])
    env = AntMazeEnv()
    assert env.frame_skip == 5 and env.dt == pytest.approx(0.1)
    assert env.action_space.shape == (8,) and env.action_space.high[0] == 30.0


def test_reset_noise_is_hiro_uniform_then_gaussian_from_np_random():
    env = AntMazeEnv()
    env.reset(seed=123)
    rng = np.random.default_rng(123)
    np.testing.assert_array_equal(env.data.qpos, env.init_qpos + rng.uniform(-0.1, 0.1, 15))
    np.testing.assert_array_equal(env.data.qvel, rng.standard_normal(14) * 0.1)
    np.testing.assert_array_equal(env.goal, rng.uniform((-4, -4), (20, 20)))  # the goal is drawn last
    dq, dv = [], []
    for _ in range(100):
        env.reset()
        dq.append(env.data.qpos - env.init_qpos)
        dv.append(env.data.qvel.copy())
    dq, dv = np.array(dq), np.array(dv)
    assert np.abs(dq).max() <= 0.1 and np.abs(dq).max() > 0.09
    assert 0.09 < dv.std() < 0.11 and abs(dv.mean()) < 0.01


# ---------------------------------------------------------------------------------------------------------------
# gymnasium and TorchRL conformance


@pytest.mark.parametrize("env_cls", [AntMazeEnv, AntGatherEnv])
def test_gymnasium_check_env(env_cls):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the ±30 action box and the infinite observation bounds are HIRO's
        check_env(env_cls())


def test_registration_is_idempotent_and_makes_both():
    assert register_ant_envs() == register_ant_envs() == (ANT_MAZE_ENV_ID, ANT_GATHER_ENV_ID)
    env = gymnasium.make(ANT_MAZE_ENV_ID, evaluate=True)
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs["desired_goal"], [0.0, 16.0])
    assert gymnasium.make(ANT_GATHER_ENV_ID).reset(seed=0)[0].shape == (50,)


@pytest.mark.parametrize("env_id", [ANT_MAZE_ENV_ID, ANT_GATHER_ENV_ID])
def test_torchrl_gymenv_specs(env_id):
    register_ant_envs()
    env = GymEnv(env_id)
    check_env_specs(env, seed=0)
    keys = set(env.observation_spec.keys())
    assert keys == (
        {"observation", "achieved_goal", "desired_goal"} if env_id == ANT_MAZE_ENV_ID else {"observation"}
    )
    if env_id == ANT_MAZE_ENV_ID:  # the numpy info values are readable by TorchRL's default reader
        reader = default_info_dict_reader(
            ["success", "dist"], spec=[Unbounded((), dtype=torch.bool), Unbounded((), dtype=torch.float64)]
        )
        env = GymEnv(env_id).set_info_dict_reader(reader)
        check_env_specs(env, seed=0)
        roll = env.rollout(3)
        torch.testing.assert_close(roll["next", "dist"].float(), -roll["next", "reward"][..., 0])


@pytest.mark.parametrize("env_cls", [AntMazeBatchEnv, AntGatherBatchEnv])
def test_batched_env_specs_and_auto_reset(env_cls):
    env = env_cls(3, seed=0, nthread=1, max_episode_steps=4)
    check_env_specs(env, seed=0)
    roll = env.rollout(10, break_when_any_done=False)
    assert roll.batch_size == torch.Size([3, 10])
    trunc = roll["next", "truncated"][..., 0]
    assert trunc[:, 3].all() and trunc[:, 7].all() and trunc.sum() == 6
    # after each truncation the next row restarts the episode: its time feature is 0
    np.testing.assert_array_equal(roll["observation"][:, [0, 4, 8], -1].numpy(), 0.0)
    assert roll["observation"][:, 3, -1].gt(0).all()


# ---------------------------------------------------------------------------------------------------------------
# Ant Maze geometry


def test_u_maze_blocks_and_free_cells():
    walls = ant_model.maze_walls()
    assert len(walls) == 18
    assert all(w.size == (4.0, 4.0, 2.0) and w.pos[2] == 2.0 for w in walls)
    centres = {w.pos[:2] for w in walls}
    assert {(0.0, 8.0), (8.0, 8.0)} <= centres  # the inner block of the U
    env = AntMazeEnv()
    assert sorted(env.free_cell_centers()) == sorted(
        [(0.0, 0.0), (8.0, 0.0), (16.0, 0.0), (16.0, 8.0), (16.0, 16.0), (8.0, 16.0), (0.0, 16.0)]
    )
    assert not any(w.contains_xy((16.0, 8.0)) for w in walls)  # the gap of the U is open
    assert any(w.contains_xy((8.0, 8.0)) for w in walls)


@pytest.mark.parametrize(
    ("origin", "direction", "distance"),
    [
        ((0, 0, 1), (0, 1, 0), 4.0),  # start → inner block face y = 4
        ((0, 0, 1), (-1, 0, 0), 4.0),  # start → outer wall face x = −4
        ((16, 0, 1), (0, 1, 0), 20.0),  # through the gap at (16, 8) up to the outer wall y = 20
        ((0, 16, 1), (0, -1, 0), 4.0),  # eval goal → inner block face y = 12
        ((0, 16, 1), (1, 0, 0), 20.0),  # along the top corridor to the outer wall x = 20
    ],
)
def test_maze_rays_hit_the_walls_where_the_layout_says(origin, direction, distance):
    env = AntMazeEnv()
    geomid = np.zeros(1, dtype=np.int32)
    mujoco.mj_forward(env.model, env.data)
    d = mujoco.mj_ray(
        env.model,
        env.data,
        np.asarray(origin, float),
        np.asarray(direction, float),
        None,
        1,
        env.torso_id,
        geomid,
    )
    assert d == pytest.approx(distance)
    assert mujoco.mj_id2name(env.model, mujoco.mjtObj.mjOBJ_GEOM, int(geomid[0])).startswith("block_")


def _throw(env, xy, velocity, steps=30):
    env.reset(seed=0)
    _place(env, xy, qvel_xy=velocity)
    traj = []
    for _ in range(steps):
        env.step(ZERO)
        traj.append(env.data.qpos[:2].copy())
    return np.array(traj)


def test_walls_stop_a_thrown_ant_and_the_gap_lets_it_through():
    maze = AntMazeEnv()
    # thrown at 10 m/s from the start toward the inner block (face y = 4): stops short of it
    assert _throw(maze, (0, 0), (0, 10))[:, 1].max() < 3.75
    # the same throw without walls goes past y = 4, so the bound above is the walls' doing
    assert _throw(AntMazeEnv(structure=(("r",),)), (0, 0), (0, 10))[:, 1].max() > 6.0
    # thrown from (16, 0) up the right arm: passes the gap cell (16, 8) and stops before the outer wall y = 20
    traj = _throw(maze, (16, 0), (0, 15))
    assert traj[:, 1].max() > 12.0 and traj[:, 1].max() < 19.75
    assert np.abs(traj[:, 0] - 16).max() < 0.5


def test_start_and_goals():
    env = AntMazeEnv()
    obs, _ = env.reset(seed=1)
    assert np.abs(obs["achieved_goal"]).max() <= 0.1 and abs(obs["observation"][2] - 0.75) <= 0.1
    goals = np.array([env.reset()[0]["desired_goal"] for _ in range(200)])
    assert goals.min() >= -4 and goals.max() <= 20 and goals.min() < -3 and goals.max() > 19
    obs, _ = env.reset(options={"eval": True})
    np.testing.assert_array_equal(obs["desired_goal"], [0.0, 16.0])
    np.testing.assert_array_equal(AntMazeEnv(evaluate=True).reset(seed=0)[0]["desired_goal"], [0.0, 16.0])
    np.testing.assert_array_equal(env.reset(options={"goal": (3.0, -1.0)})[0]["desired_goal"], [3.0, -1.0])
    np.testing.assert_array_equal(AntMazeEnv(goal=(8, 16)).reset()[0]["desired_goal"], [8.0, 16.0])


# ---------------------------------------------------------------------------------------------------------------
# observations, rewards, horizons


def test_maze_observation_layout():
    env = AntMazeEnv()
    obs, _ = env.reset(seed=0)
    assert obs["observation"].shape == (30,) and obs["observation"].dtype == np.float64
    for _ in range(3):
        obs, *_ = env.step(env.action_space.sample())
    o = obs["observation"]
    np.testing.assert_array_equal(o[:15], env.data.qpos[:15])
    np.testing.assert_array_equal(o[15:29], env.data.qvel[:14])
    assert o[29] == pytest.approx(3 * 0.001)
    np.testing.assert_array_equal(obs["achieved_goal"], env.data.qpos[:2])
    np.testing.assert_array_equal(obs["desired_goal"], env.goal)


def test_maze_reward_is_negative_distance_and_success_below_5():
    env = AntMazeEnv()
    action = np.full(8, 10.0)
    env.reset(seed=5)
    xy1 = env.step(action)[0]["achieved_goal"]
    for offset, success in ((4.99, True), (5.01, False)):
        goal = xy1 + np.array([0.0, offset])
        env.reset(seed=5, options={"goal": goal})  # same draws for the ant, no goal draw: same trajectory
        obs, reward, terminated, truncated, info = env.step(action)
        np.testing.assert_array_equal(obs["achieved_goal"], xy1)
        assert reward == pytest.approx(-offset, abs=1e-12)
        assert reward == -np.linalg.norm(env.data.qpos[:2] - goal)
        assert bool(info["success"]) is success and not terminated and not truncated
        assert env.compute_reward(obs["achieved_goal"], goal, info) == pytest.approx(reward)
    env = AntMazeEnv(terminate_on_success=True)
    env.reset(seed=5, options={"goal": xy1 + np.array([0.0, 4.99])})
    assert env.step(action)[2] is True


@pytest.mark.parametrize("env_cls", [AntMazeEnv, AntGatherEnv])
def test_episodes_are_truncated_at_500(env_cls):
    env = env_cls()
    env.reset(seed=0)
    for t in range(1, 501):
        obs, _, terminated, truncated, _ = env.step(ZERO)
        assert not terminated and truncated == (t == 500)
    o = obs["observation"] if isinstance(obs, dict) else obs
    assert o[-1] == pytest.approx(500 * (0.001 if env_cls is AntMazeEnv else 0.01))


def test_gather_layout_and_object_sampling():
    env = AntGatherEnv()
    obs, _ = env.reset(seed=0)
    assert obs.shape == (50,)
    np.testing.assert_array_equal(obs[:15], env.data.qpos[:15])
    np.testing.assert_array_equal(obs[15:29], env.data.qvel[:14])
    apples, bombs = env.sensor_readings()
    np.testing.assert_array_equal(obs[29:39], apples)
    np.testing.assert_array_equal(obs[39:49], bombs)
    assert obs[49] == 0.0 and env.step(ZERO)[0][49] == pytest.approx(0.01)
    for seed in range(5):
        env.reset(seed=seed)
        xy, is_apple = env.objects_xy, env.objects_is_apple
        assert xy.shape == (16, 2) and is_apple.sum() == 8 and is_apple[:8].all()
        assert set(np.unique(xy)) <= set(range(-10, 9, 2)) and len({tuple(p) for p in xy}) == 16
        assert not (xy == 0).all(axis=1).any()
    walls = {w.name: w for w in ant_model.gather_walls()}
    assert walls["wall4"].pos == (11.0, 0.0, 0.0) and walls["wall4"].size == (0.5, 11.5, 1.0)
    assert walls["wall1"].pos == (0.0, -11.0, 0.0) and walls["wall1"].size == (11.5, 0.5, 1.0)


def test_gather_sensor_bins_and_intensity():
    env = AntGatherEnv()
    r3 = 3.0 / math.sqrt(2.0)
    objects = (
        [(r3, r3), (5 / math.sqrt(2), 5 / math.sqrt(2)), (0.0, -4.5), (7.0, 0.0)],
        [True, True, False, True],
    )
    env.reset(seed=0, options={"objects": objects})
    _place(env, (0.0, 0.0), yaw=0.0)
    apples, bombs = env.sensor_readings()
    # apple at bearing +45°, distance 3: bin ⌊(π/4 + π)/(π/5)⌋ = 6, intensity 1 − 3/6; the apple at distance 5 in the
    # same bin is occluded, the one at distance 7 is out of range
    np.testing.assert_allclose(apples, np.eye(10)[6] * 0.5, atol=1e-12)
    # bomb at bearing −90°, distance 4.5: bin ⌊(π/2)/(π/5)⌋ = 2, intensity 0.25
    np.testing.assert_allclose(bombs, np.eye(10)[2] * 0.25, atol=1e-12)
    # turn the ant by +60°: the apple is now at −15° (bin ⌊(11π/12)/(π/5)⌋ = 4), the bomb at −150° (bin 0)
    _place(env, (0.0, 0.0), yaw=math.pi / 3)
    apples, bombs = env.sensor_readings()
    np.testing.assert_allclose(apples, np.eye(10)[4] * 0.5, atol=1e-12)
    np.testing.assert_allclose(bombs, np.eye(10)[0] * 0.25, atol=1e-12)
    # the observation carries the readings in its slots 29:39 / 39:49
    obs = env._get_obs()
    np.testing.assert_array_equal(obs[29:39], apples)
    np.testing.assert_array_equal(obs[39:49], bombs)
    # moving the ant shifts distances: 1 m closer to the bomb raises its reading to 1 − 3.5/6
    _place(env, (0.0, -1.0), yaw=0.0)
    np.testing.assert_allclose(env.sensor_readings()[1], np.eye(10)[2] * (1 - 3.5 / 6), atol=1e-12)


def test_gather_catch_rewards_and_termination():
    env = AntGatherEnv()
    env.reset(seed=0, options={"objects": ([(0.5, 0.0), (8.0, 8.0)], [True, False])})
    _place(env)
    obs, reward, terminated, _, info = env.step(ZERO)
    assert reward == 1.0 and int(info["apples"]) == 1 and not terminated
    assert env.objects_alive.tolist() == [False, True]
    assert obs[29:39].max() == 0.0  # the caught apple is no longer sensed
    assert env.step(ZERO)[1] == 0.0  # a removed apple pays once
    env.reset(seed=0, options={"objects": ([(0.0, -0.5)], [False])})
    _place(env)
    _, reward, terminated, _, info = env.step(ZERO)
    assert reward == -1.0 and int(info["bombs"]) == 1 and terminated  # no object left ⇒ the episode ends
    env.reset(seed=0, options={"objects": ([(1.5, 0.0)], [True])})
    _place(env)
    assert env.step(ZERO)[1] == 0.0  # beyond the catch radius 1


# ---------------------------------------------------------------------------------------------------------------
# the batched env replays the single env


@pytest.mark.parametrize(
    ("batch_cls", "single_cls"), [(AntMazeBatchEnv, AntMazeEnv), (AntGatherBatchEnv, AntGatherEnv)]
)
def test_batched_env_matches_single_env_step_for_step(batch_cls, single_cls):
    n, steps, horizon, seed = 3, 24, 10, 11
    batch = batch_cls(n, seed=seed, nthread=2, dtype=torch.float64, max_episode_steps=horizon)
    singles = [single_cls(max_episode_steps=horizon) for _ in range(n)]
    first = [s.reset(seed=seed + i)[0] for i, s in enumerate(singles)]
    actions = np.random.default_rng(0).uniform(-30, 30, (steps, n, 8))
    td = batch.reset()

    def obs_of(o):
        return o["observation"] if isinstance(o, dict) else o

    for i in range(n):
        np.testing.assert_array_equal(td["observation"][i].numpy(), obs_of(first[i]))
    resets = 0
    for t in range(steps):
        td["action"] = torch.as_tensor(actions[t])
        out, td = batch.step_and_maybe_reset(td)
        for i, env in enumerate(singles):
            obs, reward, terminated, truncated, _ = env.step(actions[t, i])
            np.testing.assert_array_equal(out["next", "observation"][i].numpy(), obs_of(obs))
            assert out["next", "reward"][i].item() == reward
            assert bool(out["next", "terminated"][i]) == terminated
            assert bool(out["next", "truncated"][i]) == truncated
            if isinstance(obs, dict):
                np.testing.assert_array_equal(out["next", "desired_goal"][i].numpy(), obs["desired_goal"])
            if terminated or truncated:
                resets += 1
                obs, _ = env.reset()  # the stream continues, as the batch's per-env generator does
                np.testing.assert_array_equal(td["observation"][i].numpy(), obs_of(obs))
    assert resets == 2 * n


def test_batched_maze_goals():
    env = AntMazeBatchEnv(2, evaluate=True, nthread=1, seed=0)
    np.testing.assert_array_equal(env.reset()["desired_goal"].numpy(), [[0.0, 16.0]] * 2)
    env = AntMazeBatchEnv(2, goal=(8.0, 16.0), nthread=1, seed=0)
    np.testing.assert_array_equal(env.reset()["desired_goal"].numpy(), [[8.0, 16.0]] * 2)
    goals = AntMazeBatchEnv(64, nthread=1, seed=0).reset()["desired_goal"]
    assert goals.min() >= -4 and goals.max() <= 20 and goals.std() > 5


def test_batched_env_from_a_placed_state_matches_the_single_env():
    single = AntMazeEnv()
    single.reset(seed=0, options={"goal": (0.0, 16.0)})
    _place(single, (0.0, 2.0), yaw=0.3, qvel_xy=(1.0, 6.0))  # heading into the inner block
    batch = AntMazeBatchEnv(2, goal=(0.0, 16.0), nthread=2, dtype=torch.float64, seed=0)
    td = batch.reset()
    batch.place_ant(1, single.data.qpos, single.data.qvel)
    for a in np.random.default_rng(3).uniform(-30, 30, (15, 8)):
        td["action"] = torch.as_tensor(np.stack([np.zeros(8), a]))
        td = batch.step(td)
        obs, reward, *_ = single.step(a)
        np.testing.assert_array_equal(td["next", "observation"][1].numpy()[:29], obs["observation"][:29])
        assert td["next", "reward"][1].item() == reward
        td = td["next"]
    assert single.data.qpos[1] < 3.75  # it met the wall
