"""The recipes the CLI knows (torchtune's registry): a name → the recipe module under ``hrlfd.recipes`` (shipped
from the top-level ``recipes/``), its config schema and its task's YAML file under ``recipes/configs/``.

A config is read and checked from the schema and the file alone, without importing the recipe module (and so
torch): a bad override is answered at once.

A file name may hold ``{protocol}``: the ``protocol=`` override (default: the entry's) picks the file, so
``hrlfd train door_open protocol=standard`` reads ``door_open_standard.yaml``.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import hrlfd.recipes
from hrlfd.errors import HrlfdError

#: The recipes' YAML files (``recipes/configs/``, shipped as ``hrlfd.recipes.configs``).
RECIPE_CONFIGS = Path(hrlfd.recipes.__file__).parent / "configs"

DISCRETE = ("hrlfd.recipes.hrl_discrete", "hrlfd.agents.discrete_config:DiscreteConfig")
CONTINUOUS = ("hrlfd.recipes.hrl_continuous", "hrlfd.agents.continuous_config:ContinuousConfig")


@dataclass(frozen=True)
class Entry:
    module: str
    schema: str  # ``module:class`` of the config dataclass (a module that imports no torch)
    config: str | None  # file under recipes/configs/ (None: the schema carries its own defaults)
    protocols: tuple[str, ...] = ()  # the values ``{protocol}`` may take, the default first


RECIPES: dict[str, Entry] = {
    "maze": Entry(*DISCRETE, "maze.yaml"),
    "ant_maze": Entry(*CONTINUOUS, "ant_maze.yaml"),
    "ant_gather": Entry(*CONTINUOUS, "ant_gather.yaml"),
    "door_open": Entry(*CONTINUOUS, "door_open_{protocol}.yaml", ("paper", "standard")),
    "drawer_open": Entry(*CONTINUOUS, "drawer_open_{protocol}.yaml", ("paper", "standard")),
}


def _entry(name: str) -> Entry:
    if name not in RECIPES:
        raise HrlfdError(f"unknown recipe {name!r}; expected one of {', '.join(RECIPES)}")
    return RECIPES[name]


def recipe_module(name: str) -> ModuleType:
    """The module of recipe ``name`` (one line naming the known ones if there is none)."""
    return importlib.import_module(_entry(name).module)


def recipe_schema(name: str) -> type:
    """The config dataclass of recipe ``name`` (the recipe module's ``Config``), imported without the recipe."""
    module, cls = _entry(name).schema.split(":")
    return getattr(importlib.import_module(module), cls)


def config_file(name: str, overrides: list[str] | dict[str, Any] = ()) -> Path | None:
    """The YAML file recipe ``name`` reads under these overrides (None: the Config's own defaults)."""
    entry = _entry(name)
    if entry.config is None:
        return None
    file = entry.config
    if "{protocol}" in file:
        items = (
            overrides.items()
            if isinstance(overrides, dict)
            else (o.split("=", 1) for o in overrides if "=" in o)
        )
        chosen = [str(v) for k, v in items if k == "protocol"]
        protocol = chosen[-1] if chosen else entry.protocols[0]
        if protocol not in entry.protocols:
            raise HrlfdError(f"unknown protocol {protocol!r}; expected one of {', '.join(entry.protocols)}")
        file = file.format(protocol=protocol)
    return RECIPE_CONFIGS / file


def build_config(name: str, overrides: list[str] | dict[str, Any] = ()) -> Any:
    """Recipe ``name``'s config: its schema, its task's YAML file, then ``overrides`` (validated)."""
    from hrlfd.config import parse_config

    return parse_config(recipe_schema(name), overrides, base=config_file(name, overrides))
