"""The Ant and Meta-World demo validators on small synthetic demos: what they accept, and each refusal's line."""

import pytest
import torch

from hrlfd.data.ant_demos import ANT_OBS_DIMS, register_ant_validators
from hrlfd.data.demo import DemoError, Demonstration, validate_demo
from hrlfd.data.metaworld_demos import METAWORLD_DEMO_ENV_IDS, register_metaworld_validators
from hrlfd.envs.ant_model import CTRL_LIMIT, N_ACTUATORS
from hrlfd.envs.metaworld_env import hand_workspace

T = 12


@pytest.fixture(autouse=True)
def _validators():
    register_ant_validators()
    register_metaworld_validators()


def _metaworld(task="drawer_open", **changes):
    low, high = hand_workspace(task)
    states = torch.zeros(T, 39)
    states[:, :3] = (low + high) / 2
    fields = dict(
        states=states,
        subgoals=torch.full((T, 3), 0.01),
        actions=torch.zeros(T, 4),
        env_id=METAWORLD_DEMO_ENV_IDS[task],
        subgoal_kind="relative",
        metadata={},
    )
    fields.update(changes)
    return Demonstration(**fields)


def _ant(env_id, **changes):
    fields = dict(
        states=torch.zeros(T, ANT_OBS_DIMS[env_id]),
        subgoals=torch.ones(T, 2),
        actions=torch.zeros(T, N_ACTUATORS),
        env_id=env_id,
        subgoal_kind="relative",
        metadata={},
    )
    fields.update(changes)
    return Demonstration(**fields)


@pytest.mark.parametrize("task", list(METAWORLD_DEMO_ENV_IDS))
def test_metaworld_validator(task):
    validate_demo(_metaworld(task), "ok")
    low, high = hand_workspace(task)
    states = _metaworld(task).states.clone()
    states[4, 0] = high[0] + 0.2  # the hand 20 cm past the workspace's edge at step 4
    with pytest.raises(DemoError, match="at step 4 is outside the workspace"):
        validate_demo(_metaworld(task, states=states), "bad")
    subgoals = torch.full((T, 3), 0.01)
    subgoals[7, 2] = float(high[2] - low[2]) + 0.3
    with pytest.raises(DemoError, match="subgoal at step 7 is larger than the workspace"):
        validate_demo(_metaworld(task, subgoals=subgoals), "bad")
    with pytest.raises(DemoError, match="states must have 39 dims"):
        validate_demo(_metaworld(task, states=torch.zeros(T, 30)), "bad")
    with pytest.raises(DemoError, match="subgoals must be relative"):
        validate_demo(_metaworld(task, subgoal_kind="absolute"), "bad")


@pytest.mark.parametrize("env_id", list(ANT_OBS_DIMS))
def test_ant_validator(env_id):
    validate_demo(_ant(env_id), "ok")
    width = ANT_OBS_DIMS[env_id]
    with pytest.raises(DemoError, match=f"states must have {width} dims"):
        validate_demo(_ant(env_id, states=torch.zeros(T, width + 1)), "bad")
    with pytest.raises(DemoError, match=r"subgoals must have 2 dims \(x, y\)"):
        validate_demo(_ant(env_id, subgoals=torch.ones(T, 3)), "bad")
    actions = torch.zeros(T, N_ACTUATORS)
    actions[5, 3] = CTRL_LIMIT + 1
    with pytest.raises(DemoError, match="action at step 5 is outside"):
        validate_demo(_ant(env_id, actions=actions), "bad")
    with pytest.raises(
        DemoError, match=rf"actions must be float32 \(T, {N_ACTUATORS}\), got torch.float32 \(12, 3\)"
    ):
        validate_demo(_ant(env_id, actions=torch.zeros(T, 3)), "bad")
    validate_demo(_ant(env_id, actions=None), "no actions")  # ⟨state, subgoal⟩ demos are accepted
