"""Recipe configs: dataclasses with ``key=value`` overrides through OmegaConf (typed, unknown keys rejected)."""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

import yaml
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from hrlfd.errors import HrlfdError

T = TypeVar("T")

#: Variant presets (paper §5.3): (η₂ adjacency, η₁ reachability, λ shaping). Explicit keys override them.
ALGO_PRESETS: dict[str, dict[str, float]] = {
    "hrl0": {"eta_adjacency": 0.0, "eta_reachability": 0.0, "shaping": 0.0},
    "hrac": {"eta_adjacency": 20.0, "eta_reachability": 0.0, "shaping": 0.0},
    "hrl_rs": {"eta_adjacency": 0.0, "eta_reachability": 20.0, "shaping": 1.0},
    "rbrs": {"eta_adjacency": 20.0, "eta_reachability": 20.0, "shaping": 1.0},
}


def parse_config(schema: type[T], overrides: list[str] | dict[str, Any] | None = None) -> T:
    """Build ``schema`` from ``key=value`` strings (or a dict); errors become one-line :class:`HrlfdError`."""
    base = OmegaConf.structured(schema)
    try:
        if isinstance(overrides, dict):
            merged = OmegaConf.merge(base, OmegaConf.create(overrides))
        else:
            items = list(overrides or [])
            for item in items:
                if "=" not in item:
                    raise HrlfdError(f"override {item!r} is not of the form key=value")
            merged = OmegaConf.merge(base, OmegaConf.from_dotlist(items))
        cfg = OmegaConf.to_object(merged)
    except OmegaConfBaseException as e:
        msg = str(e).splitlines()[0]
        if "Key '" in msg and "not in" in msg:
            key = msg.split("Key '")[1].split("'")[0]
            known = ", ".join(f.name for f in dataclasses.fields(schema))
            raise HrlfdError(f"unknown config key {key!r} (known keys: {known})") from None
        key = getattr(e, "full_key", None)
        raise HrlfdError(
            f"bad value for config key {key!r}: {msg}" if key else f"bad config: {msg}"
        ) from None
    except (yaml.YAMLError, ValueError, TypeError) as e:  # what YAML makes of an unparsable value
        msg = " ".join(str(e).split())[:160]
        raise HrlfdError(f"bad config override ({type(e).__name__}: {msg})") from None
    validate = getattr(cfg, "validate", None)
    if validate is not None:
        validate()
    return cfg


def to_dict(cfg: Any) -> dict[str, Any]:
    return dataclasses.asdict(cfg)


def apply_algo_preset(cfg: Any) -> None:
    """Fill the coefficients left as None from the ``algo`` preset; reject unknown variants."""
    if cfg.algo not in ALGO_PRESETS:
        raise HrlfdError(f"unknown algo {cfg.algo!r}; expected one of {', '.join(ALGO_PRESETS)}")
    for key, value in ALGO_PRESETS[cfg.algo].items():
        if getattr(cfg, key) is None:
            setattr(cfg, key, value)


def require(cond: bool, message: str) -> None:
    if not cond:
        raise HrlfdError(message)


_RANGES = {
    "non_negative": (lambda v: v >= 0, "must be ≥ 0"),
    "positive": (lambda v: v > 0, "must be > 0"),
    "at_least_one": (lambda v: v >= 1, "must be ≥ 1"),
    "unit_interval": (lambda v: 0 <= v <= 1, "must lie in [0, 1]"),
}


def require_ranges(cfg: Any, **groups: tuple[str, ...]) -> None:
    """``require_ranges(cfg, positive=("lr",), non_negative=(...), at_least_one=(...), unit_interval=(...))``:
    each named key must lie in its group's range; the first that does not is a one-line error."""
    for group, names in groups.items():
        ok, what = _RANGES[group]
        for name in names:
            value = getattr(cfg, name)
            require(ok(value), f"{name} {what}, got {value}")


def require_run_keys(cfg: Any, loggers: tuple[str, ...], devices: tuple[str, ...]) -> None:
    """The keys every recipe shares: logger, device (auto|cpu|cuda|cuda:N), checkpoint_every, ψ margins."""
    import re

    require(cfg.checkpoint_every >= 0, f"checkpoint_every must be ≥ 0, got {cfg.checkpoint_every}")
    require(cfg.adj_margin_neg >= cfg.adj_margin_pos >= 0, "need 0 ≤ adj_margin_pos ≤ adj_margin_neg")
    require(cfg.logger in loggers, f"unknown logger {cfg.logger!r}; expected one of {', '.join(loggers)}")
    require(
        cfg.device in devices or re.fullmatch(r"cuda:\d+", cfg.device) is not None,
        f"unknown device {cfg.device!r}; expected auto, cpu, cuda or cuda:N",
    )
