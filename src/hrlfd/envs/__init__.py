"""Environments (``hrlfd.envs``): the 13×17 grid Maze, MuJoCo Ant Maze and Ant Gather (one gymnasium env each and
a batched TorchRL env stepping N ants as tensors), and Meta-World door-open / drawer-open.

Importing this package registers the Ant tasks with gymnasium (``hrlfd/AntMaze-v0``, ``hrlfd/AntGather-v0``)
without importing MuJoCo; the classes in ``__all__`` load their module on first access (PEP 562), so
``from hrlfd.envs import MazeEnv`` does not import MuJoCo or Meta-World either. Importing a Meta-World env
applies the package's version-guarded Meta-World compatibility shim (:mod:`hrlfd.envs.metaworld_compat`).
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from hrlfd.envs.ant_registration import register_ant_envs

register_ant_envs()

_HOME = {
    "AntArenaEnv": "ant_model",
    "AntGatherBatchEnv": "ant_batch",
    "AntGatherEnv": "ant_gather",
    "AntMazeBatchEnv": "ant_batch",
    "AntMazeEnv": "ant_maze",
    "MazeEnv": "maze",
    "MetaWorldBatchEnv": "metaworld_batch",
    "MetaWorldEnv": "metaworld_env",
    "WallBox": "ant_walls",
    "register_ant_envs": "ant_registration",
}

__all__ = sorted(_HOME)


def __getattr__(name: str) -> Any:
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f"{__name__}.{_HOME[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
