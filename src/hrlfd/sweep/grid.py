"""A sweep's trials: a grid of ``key=value`` overrides (``seed=0-4 algo=hrac,rbrs``), named configuration sets
from YAML (``name: [key=value, ...]``), or both, as :class:`Trial` rows with one run directory name each."""

from __future__ import annotations

import itertools
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hrlfd.errors import HrlfdError

#: Keys the sweep sets per trial; a grid or configuration set may not set them.
RESERVED_KEYS = frozenset({"run_dir", "resume", "progress", "wandb_group"})
_RANGE = re.compile(r"(-?\d+)[-–](-?\d+)")


@dataclass(frozen=True)
class Trial:
    """One run of a sweep: ``hrlfd train <recipe> *overrides run_dir=<sweep>/runs/<name>``."""

    name: str
    recipe: str
    overrides: tuple[str, ...]

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "recipe": self.recipe, "overrides": list(self.overrides)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Trial:
        return cls(str(d["name"]), str(d["recipe"]), tuple(str(o) for o in d["overrides"]))

    def group(self) -> tuple[str, tuple[str, ...]]:
        """The trial's configuration: its recipe and overrides without ``seed`` (what ``hrlfd report`` pools)."""
        return self.recipe, tuple(o for o in self.overrides if o.split("=", 1)[0] != "seed")

    def seed(self) -> int | None:
        seeds = [o.split("=", 1)[1] for o in self.overrides if o.split("=", 1)[0] == "seed"]
        return int(seeds[-1]) if seeds else None


def split_item(item: str, where: str = "") -> tuple[str, str]:
    """``key=value`` as ``(key, value)``; HrlfdError for anything else or a key the sweep sets itself."""
    if not isinstance(item, str) or "=" not in item or not item.split("=", 1)[0].strip():
        raise HrlfdError(f"{where}{item!r} is not a key=value argument")
    key, value = (s.strip() for s in item.split("=", 1))
    if key in RESERVED_KEYS:
        raise HrlfdError(f"{where}{key!r} is set by the sweep for each trial, not here")
    return key, value


def expand_values(value: str) -> list[str]:
    """``"a,b"`` → ``["a", "b"]``; an integer range ``"0-4"`` (inclusive, ``–`` too) → ``["0", ..., "4"]``;
    both combine (``"0-2,7"``). Order kept, duplicates dropped."""
    out: list[str] = []
    for part in value.split(","):
        part = part.strip()
        m = _RANGE.fullmatch(part)
        if m and int(m.group(1)) <= int(m.group(2)):
            out.extend(str(v) for v in range(int(m.group(1)), int(m.group(2)) + 1))
        elif part:
            out.append(part)
    if not out:
        raise HrlfdError(f"empty value list {value!r}")
    return list(dict.fromkeys(out))


def safe_name(text: str) -> str:
    """A run directory name: whitespace, path separators and ``=`` become ``_``."""
    return re.sub(r"[\s/\\=,:]+", "_", text.strip()).strip("_") or "trial"


def grid(items: Sequence[str]) -> list[tuple[str, tuple[str, ...]]]:
    """The cartesian product of ``key=v1,v2`` items (the last key varies fastest) as ``(label, overrides)``;
    the label names the keys that take more than one value (``seed`` last, as ``s<N>``)."""
    axes: dict[str, list[str]] = {}
    for item in items:
        key, value = split_item(item)
        if key in axes:
            raise HrlfdError(f"key {key!r} is given twice")
        axes[key] = expand_values(value)
    keys = [k for k in axes if k != "seed"] + (["seed"] if "seed" in axes else [])
    out = []
    for values in itertools.product(*(axes[k] for k in keys)):
        parts = [
            f"s{v}" if k == "seed" else f"{k}={v}"
            for k, v in zip(keys, values)
            if len(axes[k]) > 1 or k == "seed"
        ]
        out.append(("-".join(parts), tuple(f"{k}={v}" for k, v in zip(keys, values))))
    return out


def load_config_set(path: str | Path) -> dict[str, list[str]]:
    """A YAML mapping ``name: [key=value, ...]`` as ``{name: overrides}``, in the file's order; HrlfdError naming
    the problem (not a non-empty mapping, a value that is not a list, a malformed, repeated or reserved key)."""
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise HrlfdError(f"{path}: cannot read a configuration set ({type(e).__name__})") from None
    if not isinstance(data, dict) or not data:
        raise HrlfdError(f"{path}: expected a non-empty mapping 'name: [key=value, ...]'")
    configs: dict[str, list[str]] = {}
    for name, overrides in data.items():
        where = f"{path}: configuration {name!r}: "
        if not isinstance(overrides, list):
            raise HrlfdError(f"{where}expected a list of key=value strings")
        keys = [split_item(o, where)[0] for o in overrides]
        if len(set(keys)) < len(keys):
            raise HrlfdError(f"{where}a key is given twice")
        configs[str(name).strip()] = [str(o).strip() for o in overrides]
    return configs


def make_trials(
    recipe: str, items: Sequence[str], configs: Mapping[str, Sequence[str]] | None = None
) -> list[Trial]:
    """Every configuration (one unnamed one without ``configs``) × every grid point of ``items``; a trial is
    named ``<config>-<grid label>``. HrlfdError when two trials would share a run directory."""
    points = grid(items)
    sets = dict(configs) if configs else {"": []}
    trials = []
    for cname, coverrides in sets.items():
        for label, overrides in points:
            grid_keys = {o.split("=", 1)[0] for o in overrides}
            both = sorted(grid_keys & {o.split("=", 1)[0] for o in coverrides})
            if both:
                raise HrlfdError(f"configuration {cname!r} and the grid both set {', '.join(both)}")
            name = safe_name("-".join(p for p in (cname, label) if p) or recipe)
            trials.append(Trial(name, recipe, (*coverrides, *overrides)))
    check_unique(trials)
    return trials


def check_unique(trials: Sequence[Trial]) -> None:
    seen: dict[str, Trial] = {}
    for t in trials:
        if t.name in seen:
            raise HrlfdError(
                f"trials {seen[t.name].overrides} and {t.overrides} share the run directory name {t.name!r}"
            )
        seen[t.name] = t


__all__ = ["RESERVED_KEYS", "Trial", "expand_values", "grid", "load_config_set", "make_trials", "safe_name"]
