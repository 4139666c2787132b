"""Environments. Importing this package registers the Ant tasks with gymnasium (``hrlfd/AntMaze-v0``,
``hrlfd/AntGather-v0``) without importing MuJoCo."""

from hrlfd.envs.ant_registration import register_ant_envs

register_ant_envs()
