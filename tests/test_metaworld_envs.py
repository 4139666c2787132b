"""Meta-World door-open / drawer-open through TorchRL: the compat shim, specs, success, seeding, scripted experts."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from torchrl.envs import GymWrapper, check_env_specs, step_mdp

from hrlfd.envs import metaworld_compat as compat
from hrlfd.envs.metaworld_env import (
    GOAL_SLICE,
    HAND_SLICE,
    OBJECT_RANGE,
    MetaWorldGymAdapter,
    SuccessInfoReader,
    expert_hand_targets,
    hand_position,
    hand_workspace,
    make_metaworld_env,
    scripted_expert,
)
from hrlfd.errors import HrlfdError

TASKS = ["door_open", "drawer_open"]


@pytest.fixture(scope="module", params=TASKS)
def env(request):
    return make_metaworld_env(request.param, seed=0)


def _reset_obs(env, n=3):
    return torch.stack([env.reset()["observation"] for _ in range(n)])


# --- the compat shim ------------------------------------------------------------------------------------------


BOTH = ("mocap_welds", "observation_space")


@pytest.mark.parametrize(
    ("mujoco", "metaworld", "needed"),
    [
        ("4.0.1", "3.0.0", BOTH),  # the pinned set
        ("3.17.0", "3.0.0", BOTH),  # mjNEQDATA became 12 in 3.17.0
        ("3.16.2", "3.0.0", ("observation_space",)),  # the stale space does not depend on MuJoCo
        ("3.3.0", "3.0.0", ("observation_space",)),
        ("4.0.1", "3.1.1", ()),  # another metaworld line: not ours to patch blindly
        ("4.0.1", "2.0.0", ()),
    ],
)
def test_guard_versions(mujoco, metaworld, needed):
    assert compat.needed_patches(mujoco, metaworld) == needed
    assert compat.needs_metaworld_compat(mujoco, metaworld) is bool(needed)


def test_shim_noop_when_guard_false_partial_per_guard_and_idempotent(monkeypatch):
    from metaworld import sawyer_xyz_env as sxe

    assert compat.needed_patches() == BOTH  # installed: mujoco 4.0.1 + metaworld 3.0.0
    try:
        compat.revert_metaworld_compat()
        assert compat.applied_patches() == ()
        monkeypatch.setattr(compat, "installed_versions", lambda: ("4.0.1", "3.1.1"))
        assert compat.apply_metaworld_compat() == ()  # guard false: a no-op ...
        assert compat.applied_patches() == ()
        with pytest.raises(ValueError, match="broadcast"):  # ... so the upstream bug shows on mujoco 4
            gym.make("Meta-World/MT1", env_name="door-open-v3", seed=0)
        monkeypatch.setattr(compat, "installed_versions", lambda: ("3.3.0", "3.0.0"))
        assert compat.apply_metaworld_compat() == ("observation_space",)  # each patch has its own guard
        monkeypatch.undo()
    finally:
        assert compat.apply_metaworld_compat() == BOTH
    welds, set_task = sxe.SawyerMocapBase.reset_mocap_welds, sxe.SawyerXYZEnv.set_task
    assert compat.apply_metaworld_compat() == BOTH  # idempotent: nothing re-wrapped
    assert sxe.SawyerMocapBase.reset_mocap_welds is welds and sxe.SawyerXYZEnv.set_task is set_task


def test_weld_rows_keep_metaworld_values_and_zero_the_new_column(env):
    import mujoco

    model = env._env.unwrapped.model
    assert model.eq_data.shape[1] == mujoco.mjNEQDATA == 12
    welds = [i for i in range(model.neq) if model.eq_type[i] == mujoco.mjtEq.mjEQ_WELD]
    assert welds
    for i in welds:
        np.testing.assert_array_equal(model.eq_data[i], [0, 0, 0, 0, 0, 0, -1, 0, 0, 0, 5, 0])


@pytest.mark.filterwarnings("ignore:.*maximum and minimum values are equal")
def test_stale_observation_space_bug_and_fix():
    from metaworld import sawyer_xyz_env as sxe
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS

    tasks = gym.make("Meta-World/MT1", env_name="door-open-v3", seed=0).get_wrapper_attr("tasks")
    raw = ALL_V3_ENVIRONMENTS["door-open-v3"]()
    original_set_task = getattr(sxe.SawyerXYZEnv.set_task, compat._PATCH_MARK)
    original_set_task(raw, tasks[0])
    obs, _ = raw.reset()
    assert not raw.observation_space.contains(obs)  # upstream: goal bounds stay [0, 0]
    raw.set_task(tasks[1])  # patched
    obs, _ = raw.reset()
    assert raw.observation_space.contains(obs)
    np.testing.assert_array_equal(raw.observation_space.low[GOAL_SLICE], raw.goal_space.low)


def test_observation_space_contains_every_observation(env):
    adapter = env._env
    for gym_env in (adapter, adapter.env):  # ours (float32) and Meta-World's own chain (float64)
        gym_env.action_space.seed(0)
        obs, _ = gym_env.reset()
        outside = int(not gym_env.observation_space.contains(obs))
        for _ in range(200):
            obs, *_ = gym_env.step(gym_env.action_space.sample())
            outside += not gym_env.observation_space.contains(obs)
        assert outside == 0


# --- the TorchRL env --------------------------------------------------------------------------------------------


def test_check_env_specs_and_success_key(env):
    check_env_specs(env)
    td = env.rollout(20, break_when_any_done=False)
    for key in (("next", "success"), "success"):
        assert td[key].dtype == torch.bool
        assert td[key].shape == td["next", "done"].shape == (20, 1)
    assert not td["success"][0].any()  # the reset value
    assert td["next", "observation"].dtype == torch.float32
    assert env.full_observation_spec["success"].dtype == torch.bool


def test_lean_step_matches_plain_gym_wrapper(env):
    plain = GymWrapper(MetaWorldGymAdapter(make_metaworld_env(env.task, seed=0)._env.env), device="cpu")
    ours = make_metaworld_env(env.task, seed=0)
    plain.set_info_dict_reader(SuccessInfoReader())
    assert ours.specs == plain.specs
    actions = torch.empty(40, 4).uniform_(-1, 1, generator=torch.Generator().manual_seed(0))
    outs = []
    for e in (ours, plain):
        td, steps = e.reset(), []
        for a in actions:
            td["action"] = a
            td = e.step(td)
            steps.append(td["next"].clone())
            td = step_mdp(td)
        outs.append(torch.stack(steps))
    assert (outs[0] == outs[1]).all()


def test_unknown_task_and_bad_horizon_raise_one_line():
    with pytest.raises(HrlfdError, match="unknown Meta-World task 'door-open-v3'") as err:
        make_metaworld_env("door-open-v3", seed=0)
    assert "\n" not in str(err.value)
    with pytest.raises(HrlfdError, match="max_episode_steps"):
        make_metaworld_env("door_open", seed=0, max_episode_steps=501)
    with pytest.raises(HrlfdError, match="unknown Meta-World task 'reach'"):
        scripted_expert("reach")


@pytest.mark.parametrize("task", TASKS)
def test_seeds_give_held_out_variations(task):
    a, b, c = (make_metaworld_env(task, seed=s) for s in (0, 0, 1))
    obs_a, obs_b, obs_c = _reset_obs(a), _reset_obs(b), _reset_obs(c)
    assert torch.equal(obs_a, obs_b)  # same seed, same episodes
    assert not torch.equal(obs_a[0], obs_a[1])  # a new variation at every reset
    for i in range(3):  # another seed: other object and goal positions
        for j in range(3):
            assert not torch.allclose(obs_a[i, 4:7], obs_c[j, 4:7])
            assert not torch.allclose(obs_a[i, GOAL_SLICE], obs_c[j, GOAL_SLICE])
    a.set_seed(7)
    first = _reset_obs(a, 2)
    a.set_seed(7)
    assert torch.equal(first, _reset_obs(a, 2))  # TorchRL's set_seed re-seeds the pick order


def test_hand_is_the_achieved_goal_and_stays_in_workspace(env):
    low, high = hand_workspace(env.task)
    unwrapped = env._env.unwrapped
    np.testing.assert_allclose(low.numpy(), unwrapped.mocap_low, atol=1e-6)
    np.testing.assert_allclose(high.numpy(), unwrapped.mocap_high, atol=1e-6)
    assert torch.equal(env.hand_low, low) and env.hand_slice == HAND_SLICE
    td = env.rollout(100, auto_reset=True)
    hand = hand_position(td["next", "observation"])
    torch.testing.assert_close(
        hand[-1].double(), torch.from_numpy(unwrapped.get_endeff_pos().copy()), atol=1e-6, rtol=0
    )
    assert ((hand >= low - 0.02) & (hand <= high + 0.02)).all()


def test_scripted_expert_types_range_and_no_input_mutation():
    expert = scripted_expert("door_open")
    obs = make_metaworld_env("door_open", seed=0).reset()["observation"]
    before = obs.clone()
    action = expert(obs)
    assert isinstance(action, torch.Tensor) and action.dtype == torch.float32 and action.shape == (4,)
    assert torch.equal(obs, before)  # Meta-World's policies edit their input in place; ours copies
    np.testing.assert_array_equal(expert(obs.numpy()), action.numpy())
    assert expert(obs.expand(3, -1)).shape == (3, 4)
    assert action.abs().max() <= 1


@pytest.mark.parametrize("task", TASKS)
def test_scripted_expert_succeeds_through_our_wrapper(task):
    """The dependency choice: Meta-World's own experts solve ≥ 90% of held-out variations on mujoco 4 + shim.

    30 episodes per task: 10 variations for each of 3 env seeds (each seed draws its own 50). The door expert fails
    on a few variations whatever the MuJoCo version (with mujoco 3.3.0 and no shim, the same seeds fail the same
    way), so 10 episodes would be too few for a 90% threshold; upstream's own expert test asks for 80% over 30.
    """
    act = scripted_expert(task)

    def expert(td):  # a plain callable: TensorDictModule adds ~40 µs a call (tensordict's from_any)
        return td.set("action", act(td["observation"]))

    successes = []
    for seed in range(100, 103):
        env = make_metaworld_env(task, seed=seed, terminate_on_success=True)
        for _ in range(10):
            td = env.rollout(500, expert, break_when_any_done=True)
            success = td["next", "success"].squeeze(-1)
            successes.append(bool(success.any()))
            if success.any():  # the episode stopped at its first success
                assert success.sum() == 1 and success[-1] and td["next", "terminated"][-1]
            else:
                assert td.shape[0] == 500 and td["next", "truncated"][-1]
    assert np.mean(successes) >= 0.9, successes
    # control: random actions do not succeed, so success is not trivially True (and the horizon is honoured)
    random_td = make_metaworld_env(task, seed=100, max_episode_steps=100).rollout(150)
    assert random_td.shape == (100,) and random_td["next", "truncated"][-1]
    assert not random_td["next", "success"].any()


@pytest.mark.parametrize("task", TASKS)
def test_expert_hand_targets_reproduce_the_scripted_experts_moves(task):
    """The batched oracle targets: clip(p (x* − hand)) must equal the scripted expert's xyz action at every step of
    its own episodes (all phases: above the object, down, pull/push), for a whole batch at once."""
    act = scripted_expert(task)
    env = make_metaworld_env(task, seed=3, max_episode_steps=150)
    obs = torch.cat(
        [
            env.rollout(150, lambda td: td.set("action", act(td["observation"])))["observation"]
            for _ in range(2)
        ]
    ).double()
    target, gain = expert_hand_targets(task, obs)
    moves = (gain.unsqueeze(-1) * (target - obs[:, :3])).clamp(-1, 1)
    torch.testing.assert_close(moves.float(), act(obs.float())[:, :3], atol=1e-4, rtol=0)
    # each phase (above the object, down to it, pull/push) has its own offset from the object
    phases = torch.unique((target - obs[:, 4:7]).round(decimals=4), dim=0)
    assert phases.shape[0] == 3, phases
    assert (target - obs[:, :3]).norm(dim=-1).max() > 0.1  # the targets are not the hand itself
    with pytest.raises(HrlfdError, match="unknown Meta-World task 'reach'; expected one of"):
        expert_hand_targets("reach", obs)


@pytest.mark.parametrize("task", TASKS)
def test_object_range_is_metaworlds_and_bounds_the_held_out_variations(task):
    """The recipes' reachability radius m is derived from OBJECT_RANGE: it must be the range Meta-World draws the
    object from, and the held-out variations' handles (obs[4:7] at reset: the object plus a fixed offset; 12
    variations, six resets of two sub-envs) must spread no wider than it."""
    from hrlfd.envs.metaworld_batch import MetaWorldBatchEnv

    low, high = (np.array(b) for b in OBJECT_RANGE[task])
    env = MetaWorldBatchEnv(task, 2, seed=1000)  # each reset draws the next of a sub-env's 50 variations
    space = env.envs[0].unwrapped._random_reset_space
    np.testing.assert_allclose(space.low[:3], low)
    np.testing.assert_allclose(space.high[:3], high)
    objects = torch.cat([env.reset()["observation"][:, 4:7] for _ in range(6)]).numpy()
    assert objects.shape == (12, 3) and len(np.unique(objects.round(4), axis=0)) == 12
    spread = np.ptp(objects, axis=0)
    assert (spread <= high - low + 1e-3).all()
    assert spread.max() > 0.05  # the variations do move the object


def test_a_memoized_mt1_gives_the_same_variations_and_is_built_once(monkeypatch):
    """``memoize_mt1``: a second env of the same (task, seed) reuses MT1's 50 variations, its resets equal those of
    an env built from an unmemoized MT1, and numpy's global random state is left as it was."""
    import metaworld

    from hrlfd.envs.metaworld_env import memoize_mt1

    memoize_mt1()
    memo = metaworld.MT1
    memo.cache_clear()

    def resets():
        env = make_metaworld_env("drawer_open", seed=321)
        return torch.stack([env.reset()["observation"] for _ in range(3)])

    state = np.random.get_state()[1].copy()
    first, second = resets(), resets()
    info = memo.cache_info()
    assert torch.equal(first, second) and (info.misses, info.hits) == (1, 1)
    assert (np.random.get_state()[1] == state).all()
    monkeypatch.setattr(metaworld, "MT1", memo.unmemoized)
    assert torch.equal(resets(), first)
    assert memo.cache_info().misses == 1  # the unmemoized MT1 was used
