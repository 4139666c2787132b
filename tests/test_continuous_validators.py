"""The Ant and Meta-World demo validators on small synthetic demos: what they accept, and each refusal's line."""

import pytest
import torch

from hrlfd.data.ant_demos import ANT_OBS_DIMS, register_ant_validators
from hrlfd.data.demo import DemoError, Demonstration, validate_demo
from hrlfd.data.metaworld_demos import METAWORLD_DEMO_ENV_IDS, WORKSPACE_SLACK, register_metaworld_validators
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


@pytest.mark.parametrize("task", list(METAWORLD_DEMO_ENV_IDS))
def test_metaworld_workspace_edges_and_slack(task):
    """The hand may lag the clipped mocap target by up to WORKSPACE_SLACK on either side of every axis; a subgoal
    may span the workspace (+ slack) in either direction. Just inside is accepted, just beyond is refused."""
    low, high = hand_workspace(task)
    extent = high - low + WORKSPACE_SLACK
    for axis in range(3):
        for edge, sign in ((high, 1.0), (low, -1.0)):
            states = _metaworld(task).states.clone()
            states[2, axis] = edge[axis] + sign * (WORKSPACE_SLACK - 0.01)
            validate_demo(_metaworld(task, states=states), "inside the slack")
            states[9, axis] = edge[axis] + sign * (WORKSPACE_SLACK + 0.01)
            with pytest.raises(DemoError, match=r"hand position \(.*\) at step 9 is outside the workspace"):
                validate_demo(_metaworld(task, states=states), "bad")
        for sign in (1.0, -1.0):
            subgoals = torch.full((T, 3), 0.01)
            subgoals[3, axis] = sign * (float(extent[axis]) - 0.01)
            validate_demo(_metaworld(task, subgoals=subgoals), "a subgoal across the workspace")
            subgoals[6, axis] = sign * (float(extent[axis]) + 0.01)
            with pytest.raises(DemoError, match="subgoal at step 6 is larger than the workspace"):
                validate_demo(_metaworld(task, subgoals=subgoals), "bad")


@pytest.mark.parametrize("task", list(METAWORLD_DEMO_ENV_IDS))
def test_metaworld_subgoal_and_action_layout(task):
    env_id = METAWORLD_DEMO_ENV_IDS[task]
    with pytest.raises(DemoError, match=rf"subgoals must have 3 dims \(hand x, y, z\) for '{env_id}', got 2"):
        validate_demo(_metaworld(task, subgoals=torch.zeros(T, 2)), "bad")
    with pytest.raises(DemoError, match=r"actions must be float32 \(T, 4\), got torch.float32 \(12, 8\)"):
        validate_demo(_metaworld(task, actions=torch.zeros(T, 8)), "bad")
    actions = torch.zeros(T, 4)
    actions[8, 3] = -1.0 - 5e-7  # within the tolerance (1e-6)
    validate_demo(_metaworld(task, actions=actions), "at the bound")
    actions[10, 1] = 1.01
    with pytest.raises(DemoError, match="action at step 10 is outside ±1"):
        validate_demo(_metaworld(task, actions=actions), "bad")
    validate_demo(_metaworld(task, actions=None), "no actions")


def test_an_ant_demo_of_the_other_task_is_refused_by_its_state_width():
    """Ant Maze states (30-d) under Ant Gather's id (50-d, the sensors) and the converse: one line each."""
    (maze_id, maze_w), (gather_id, gather_w) = sorted(ANT_OBS_DIMS.items(), key=lambda kv: kv[1])
    assert maze_w < gather_w
    with pytest.raises(DemoError, match=f"states must have {gather_w} dims for '{gather_id}', got {maze_w}"):
        validate_demo(_ant(gather_id, states=torch.zeros(T, maze_w)), "bad")
    with pytest.raises(DemoError, match=f"states must have {maze_w} dims for '{maze_id}', got {gather_w}"):
        validate_demo(_ant(maze_id, states=torch.zeros(T, gather_w)), "bad")
    with pytest.raises(DemoError, match=f"states must have {maze_w} dims for '{maze_id}', got {maze_w - 1}"):
        validate_demo(_ant(maze_id, states=torch.zeros(T, maze_w - 1)), "bad")
