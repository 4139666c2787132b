"""hrlfd: hierarchical reinforcement learning from one suboptimal demonstration, on TorchRL.

Importing the package registers the Ant tasks with gymnasium (``hrlfd/AntMaze-v0``, ``hrlfd/AntGather-v0``;
registration imports neither MuJoCo nor dm_control). The public surfaces are :mod:`hrlfd.envs`,
:mod:`hrlfd.transforms`, :mod:`hrlfd.losses`, :mod:`hrlfd.modules` and the recipes in :mod:`hrlfd.recipes`.
"""

from hrlfd.envs.ant_registration import ANT_ENV_IDS, register_ant_envs

__version__ = "0.1.0"

register_ant_envs()

__all__ = ["ANT_ENV_IDS", "__version__", "register_ant_envs"]
