import torch
from tensordict import TensorDict
from torchrl.envs import Compose, TransformedEnv, check_env_specs

from hrlfd.envs.maze import MazeEnv
from hrlfd.transforms.subgoal import IntrinsicReward, SegmentAggregator, SubgoalTransition


def _env(batch=(4,), k=5, relative=False, seed=0, max_steps=200):
    return TransformedEnv(
        MazeEnv(batch, seed=seed, max_steps=max_steps),
        Compose(
            SubgoalTransition(k, 2, relative=relative),
            IntrinsicReward("distance" if relative else "reached", 2, relative=relative),
            SegmentAggregator(k, 2, ()),
        ),
    )


class _Subgoals:
    """A stand-in manager: writes a fresh random subgoal where ``replan`` is set."""

    def __call__(self, td):
        g = torch.rand(*td.batch_size, 2) * 10
        td["subgoal"] = torch.where(td["replan"], g, td["subgoal"])
        td["action"] = torch.randint(4, td.batch_size)
        return td


def test_specs():
    check_env_specs(_env())
    check_env_specs(_env(relative=True))


def test_relative_subgoal_transition_h():
    td = _env(relative=True, k=5).rollout(40, _Subgoals(), break_when_any_done=False)
    s, g, s2 = td["observation"], td["subgoal"], td["next", "observation"]
    torch.testing.assert_close(td["next", "subgoal"], s + g - s2)
    # between replans the policy keeps the transitioned subgoal
    keep = ~td["replan"][:, 1:].squeeze(-1)
    torch.testing.assert_close(td["subgoal"][:, 1:][keep], td["next", "subgoal"][:, :-1][keep])
    r = td["next", "intrinsic_reward"]
    torch.testing.assert_close(r, -(s + g - s2).norm(dim=-1, keepdim=True))


def test_absolute_subgoal_is_held_and_reached_reward():
    td = _env(relative=False, k=5).rollout(40, _Subgoals(), break_when_any_done=False)
    torch.testing.assert_close(td["next", "subgoal"], td["subgoal"])
    s2, g = td["next", "observation"], td["subgoal"]
    expected = ((s2 - g).abs().amax(-1, keepdim=True) <= 0.5).float()
    torch.testing.assert_close(td["next", "intrinsic_reward"], expected)


def test_replan_every_k_steps_and_at_episode_start():
    td = _env(batch=(2,), k=5).rollout(23, _Subgoals(), break_when_any_done=False)
    assert not td["next", "done"].any()  # one episode: every k steps from its start
    for b in range(2):
        assert td["replan"][b].squeeze(-1).nonzero().squeeze(-1).tolist() == [0, 5, 10, 15, 20]
    assert td["subgoal_step"].max() == 4
    # 8-step episodes (time-outs at steps 7 and 15): the count restarts with each episode, mid-segment
    td = _env(batch=(2,), k=5, max_steps=8).rollout(23, _Subgoals(), break_when_any_done=False)
    for b in range(2):
        assert td["next", "done"][b].squeeze(-1).nonzero().squeeze(-1).tolist() == [7, 15]
        assert td["replan"][b].squeeze(-1).nonzero().squeeze(-1).tolist() == [0, 5, 8, 13, 16, 21]
        assert td["subgoal_step"][b, [7, 8, 12, 13]].squeeze(-1).tolist() == [2, 0, 4, 0]


def test_partial_reset_keeps_other_envs_counters():
    env = _env(batch=(3,), k=5)
    td = env.reset()
    pol = _Subgoals()
    for _ in range(3):
        td = env.step(pol(td))
        td = env.step_mdp(td) if hasattr(env, "step_mdp") else td["next"]
    before = td["subgoal_step"].clone()
    td["_reset"] = torch.tensor([[True], [False], [False]])
    out = env.reset(td)
    assert out["subgoal_step"][0].item() == 0 and out["replan"][0].item()
    assert torch.equal(out["subgoal_step"][1:], before[1:])


def test_segment_aggregates_k_steps():
    k = 5
    # 13-step episodes: segments of 5, 5 and 3 steps (the last one cut by the time-out)
    td = _env(batch=(3,), k=k, max_steps=13).rollout(60, _Subgoals(), break_when_any_done=False)
    ends = td["next", "replan"].squeeze(-1)
    lengths = td["next", "segment", "length"][ends].reshape(-1).tolist()
    assert sorted(set(lengths)) == [3, k] and lengths.count(3) == 3 * 4  # four time-outs in each env
    for b in range(3):
        for t in ends[b].nonzero().squeeze(-1).tolist():
            seg = td["next", "segment"][b, t]
            n = int(seg["length"])
            start = t - n + 1
            assert td["replan"][b, start].item()
            torch.testing.assert_close(seg["observation"], td["observation"][b, start])
            torch.testing.assert_close(seg["subgoal"], td["subgoal"][b, start])
            torch.testing.assert_close(seg["reward"], td["next", "reward"][b, start : t + 1].sum(0))
            assert torch.equal(seg["action_seq"][:n], td["action"][b, start : t + 1])
            torch.testing.assert_close(seg["obs_seq"][1 : n + 1], td["next", "observation"][b, start : t + 1])
            assert n == k or td["next", "done"][b, t].item()


def test_invalid_arguments():
    import pytest

    with pytest.raises(ValueError, match="k must be ≥ 1, got 0"):
        SubgoalTransition(0)
    with pytest.raises(ValueError, match="unknown intrinsic reward kind 'nope'"):
        IntrinsicReward("nope")
    _ = TensorDict
