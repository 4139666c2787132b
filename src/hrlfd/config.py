"""Recipe configs: dataclasses with ``key=value`` overrides through OmegaConf (typed, unknown keys rejected)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, TypeVar

import yaml
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from hrlfd.errors import HrlfdError

#: The values ``device=`` takes besides ``cuda:N``.
DEVICES = ("auto", "cpu", "cuda")

T = TypeVar("T")

#: Variant presets (paper §5.3): η₂ adjacency, η₁ reachability, λ the controller's shaping, λ_h the manager's
#: (LfD-HRL, a baseline: Brys et al. 2015 at both levels, :mod:`hrlfd.losses.lfd_hrl`). Explicit keys override them.
#: ``forger`` (ForgER, Skrynnik et al. 2021) is HRL-0 plus the demo replay of the ``forger_*`` keys; ``a2`` (A²,
#: Yang et al. 2022) the flat controller sequenced by the demo's waypoints (``a2_*`` keys); ``uof`` (UOF, Yang et
#: al. 2021) options over those waypoints (``uof_*`` keys). ``rbrs_forger`` (ours) is ``rbrs``'s terms under
#: ForgER's imitation phase and demo replay.
ALGO_PRESETS: dict[str, dict[str, float]] = {
    "hrl0": {"eta_adjacency": 0.0, "eta_reachability": 0.0, "shaping": 0.0, "manager_shaping": 0.0},
    "hrac": {"eta_adjacency": 20.0, "eta_reachability": 0.0, "shaping": 0.0, "manager_shaping": 0.0},
    "hrl_rs": {"eta_adjacency": 0.0, "eta_reachability": 20.0, "shaping": 1.0, "manager_shaping": 0.0},
    "rbrs": {"eta_adjacency": 20.0, "eta_reachability": 20.0, "shaping": 1.0, "manager_shaping": 0.0},
    "lfd_hrl": {"eta_adjacency": 0.0, "eta_reachability": 0.0, "shaping": 1.0, "manager_shaping": 1.0},
    "lfd_hrl_ac": {"eta_adjacency": 20.0, "eta_reachability": 0.0, "shaping": 1.0, "manager_shaping": 1.0},
    "forger": {"eta_adjacency": 0.0, "eta_reachability": 0.0, "shaping": 0.0, "manager_shaping": 0.0},
    "a2": {"eta_adjacency": 0.0, "eta_reachability": 0.0, "shaping": 0.0, "manager_shaping": 0.0},
    "uof": {"eta_adjacency": 0.0, "eta_reachability": 0.0, "shaping": 0.0, "manager_shaping": 0.0},
    "rbrs_forger": {"eta_adjacency": 20.0, "eta_reachability": 20.0, "shaping": 1.0, "manager_shaping": 0.0},
}

#: The presets whose demonstration enters through replay (ForgER, :mod:`hrlfd.data.forger`), not a loss term.
DEMO_REPLAY_ALGOS = ("forger", "rbrs_forger")
#: The presets without a learnt manager: the demo's waypoints sequence a flat goal-conditioned policy (A²,
#: :mod:`hrlfd.transforms.waypoints`).
WAYPOINT_ALGOS = ("a2",)
#: The presets whose manager is a discrete choice among the demo's waypoints (UOF, :mod:`hrlfd.losses.uof`).
OPTION_ALGOS = ("uof",)


def parse_config(
    schema: type[T], overrides: list[str] | dict[str, Any] | None = None, base: str | Path | None = None
) -> T:
    """Build ``schema`` from its task's YAML file (``base``, else the schema's ``CONFIG_FILE`` when it has one),
    then ``key=value`` strings (or a dict); errors become one-line :class:`HrlfdError`."""
    base = base or getattr(schema, "CONFIG_FILE", None)
    try:
        base = _base_layer(schema, None if base is None else Path(base))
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


def _base_layer(schema: type, path: Path | None):
    """The schema's structured config merged with its YAML file: built once per (schema, file, file version),
    since OmegaConf's structured conversion of a ~200-field dataclass dominates a parse. ``OmegaConf.merge``
    copies its inputs, so the cached layer is never changed by the overrides merged onto it."""
    stamp = None
    if path is not None:
        stat = path.stat()
        stamp = (str(path.resolve()), stat.st_mtime_ns, stat.st_size)
    key = (schema, stamp)
    layer = _BASE_LAYERS.get(key)
    if layer is None:
        layers = [OmegaConf.structured(schema)]
        if path is not None:
            layers.append(OmegaConf.load(path))
        layer = _BASE_LAYERS[key] = OmegaConf.merge(*layers)
    return layer


_BASE_LAYERS: dict[tuple, Any] = {}


def knob(default: Any, doc: str, range: str | None = None, choices: tuple[Any, ...] | None = None) -> Any:
    """A config field with its one-line ``doc`` and its allowed values beside it: ``range`` one of
    ``non_negative``, ``positive``, ``at_least_one``, ``unit_interval`` (checked by :func:`check_knobs`, ``None``
    values pass: they come from a preset), or ``choices``."""
    meta = {"doc": doc, "range": range, "choices": choices}
    return dataclasses.field(default=default, metadata=meta)


def check_knobs(cfg: Any) -> None:
    """Every field declared with :func:`knob` lies in its range or among its choices (one-line error)."""
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if value is None:
            continue
        if f.metadata.get("range") is not None:
            ok, what = _RANGES[f.metadata["range"]]
            require(ok(value), f"{f.name} {what}, got {value}")
        choices = f.metadata.get("choices")
        if choices is not None:
            require(value in choices, f"unknown {f.name} {value!r}; expected one of {', '.join(choices)}")


def describe(cfg: Any) -> list[str]:
    """``key: value  # doc [range]`` for every field of ``cfg``, in declaration order (``hrlfd config``)."""
    lines = []
    for f in dataclasses.fields(cfg):
        value = (
            yaml.safe_dump(getattr(cfg, f.name), default_flow_style=True).strip().removesuffix("...").strip()
        )
        doc = f.metadata.get("doc", "")
        allowed = f.metadata.get("range") or (
            "|".join(map(str, f.metadata["choices"])) if f.metadata.get("choices") else ""
        )
        note = f"  # {doc}" + (f" [{allowed}]" if allowed else "") if doc else ""
        lines.append(f"{f.name}: {value}{note}")
    return lines


def to_dict(cfg: Any) -> dict[str, Any]:
    return dataclasses.asdict(cfg)


def apply_algo_preset(cfg: Any) -> None:
    """Fill the coefficients left as None from the ``algo`` preset; reject unknown variants."""
    if cfg.algo not in ALGO_PRESETS:
        raise HrlfdError(f"unknown algo {cfg.algo!r}; expected one of {', '.join(ALGO_PRESETS)}")
    for key, value in ALGO_PRESETS[cfg.algo].items():
        if getattr(cfg, key) is None:
            setattr(cfg, key, value)


#: Keys added after runs were saved without them, each with the value that reproduces the code from before it
#: (the earlier behaviour, which need not be today's default): a saved config that lacks one is read with it.
ADDED_KEYS: dict[str, Any] = {
    "reach_goal_radius": "m",
    "reach_lead": 0,
    "compile": False,
    "cudagraphs": False,
    "ctrl_max_grad_norm": 0.0,
}


def upgrade_saved_config(schema: type, saved: dict[str, Any], run_dir: str | Path) -> dict[str, Any]:
    """``saved`` with the keys of :data:`ADDED_KEYS` that ``schema`` has and ``saved`` lacks filled in; a config
    that lacks any other key of ``schema`` is refused in one line: it was saved by an earlier version of hrlfd
    whose behaviour for that key is not known here, so the run cannot be resumed or rebuilt."""
    names = [f.name for f in dataclasses.fields(schema) if f.init]
    filled = {**{k: ADDED_KEYS[k] for k in names if k in ADDED_KEYS and k not in saved}, **saved}
    missing = [n for n in names if n not in filled]
    if missing:
        raise HrlfdError(
            f"run '{run_dir}' was saved by an earlier version of hrlfd (its config lacks "
            f"{', '.join(missing[:5])}{', …' if len(missing) > 5 else ''}): it cannot be resumed or evaluated"
        )
    return filled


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
        cfg.collector != "ray" or cfg.num_workers >= 1,
        f"collector=ray needs num_workers ≥ 1 (the remote collectors), got {cfg.num_workers}",
    )
    require(
        cfg.device in devices or re.fullmatch(r"cuda:\d+", cfg.device) is not None,
        f"unknown device {cfg.device!r}; expected auto, cpu, cuda or cuda:N",
    )


# ---------------------------------------------------------------------------------------------- sections
# The keys every recipe shares, declared once with their docs and ranges; each task's YAML file gives their
# values (``???``: no value outside a task's file). A recipe's config inherits the sections it uses and adds its
# family's own keys, so overrides stay flat (``m=3``, not ``hierarchy.m=3``).
_ = "???"


@dataclasses.dataclass
class RunConfig:
    """What a run is: recipe, variant, seed, budget, demo, device, logging, collection, evaluation, checkpoints."""

    recipe: str = knob(_, "the task's recipe name (hrlfd train <recipe>)")
    algo: str = knob(_, "variant: fills η₂, η₁, λ, λ_h left null", choices=tuple(ALGO_PRESETS))
    seed: int = knob(_, "seed of torch, NumPy, Python and the envs")
    frames: int = knob(_, "env steps of the run (all phases)", "positive")
    demo: str | None = knob(_, "a shipped demo name or a demo file; null: none (hrl0, hrac ignore it)")
    device: str = knob(_, "auto | cpu | cuda | cuda:N (auto: CUDA when available)")
    logger: str = knob(_, "wandb (offline by default) | csv | none; metrics.csv is always written")
    wandb_mode: str = knob(
        _, "W&B mode: offline (no account or network) | online", choices=("offline", "online")
    )
    project: str = knob(_, "W&B project")
    wandb_group: str | None = knob(_, "W&B group of the run (null: none; hrlfd sweep sets its sweep's name)")
    run_dir: str | None = knob(_, "run directory (null: runs/<recipe>-<algo>-s<seed>-<time>-<pid>)")
    progress: bool = knob(_, "show a progress bar")
    threads: int = knob(_, "torch threads of the training process", "at_least_one")
    num_envs: int = knob(_, "envs stepped together as one batched env", "at_least_one")
    rollout_len: int = knob(_, "steps per env per collector batch", "at_least_one")
    num_workers: int = knob(_, "> 0: TorchRL MultiSyncCollector over that many processes", "non_negative")
    collector: str = knob(
        _,
        "local: this machine (one process, or num_workers processes) | ray: num_workers remote collectors "
        "on TorchRL's RayCollector (on ray_address's cluster, or a local Ray)",
        choices=("local", "ray"),
    )
    ray_address: str | None = knob(_, "collector=ray: the Ray cluster to join (null: start a local Ray)")
    max_steps: int = knob(_, "steps before an episode times out", "at_least_one")
    hidden: int = knob(_, "hidden width of the manager's and controller's MLPs", "at_least_one")
    eval_every: int = knob(_, "frames between evaluations", "at_least_one")
    eval_episodes: int = knob(
        _, "episodes per evaluation (one per env of the evaluation batch)", "at_least_one"
    )
    checkpoint_every: int = knob(
        _, "frames between checkpoints (0: only at frame 0, the end, on signals)", "non_negative"
    )


@dataclasses.dataclass
class HierarchyConfig:
    """The two levels and the paper's terms: k, η₂ (adjacency), η₁ (reachability), λ (shaping), m, ε_k; λ_h."""

    k: int = knob(_, "subgoal period: the manager proposes a subgoal every k steps", "at_least_one")
    eta_adjacency: float | None = knob(
        _, "η₂, the adjacency hinge's weight (null: from algo)", "non_negative"
    )
    eta_reachability: float | None = knob(
        _, "η₁, the reachability term's weight (null: from algo)", "non_negative"
    )
    shaping: float | None = knob(_, "λ, the similarity shaping's weight (null: from algo)", "non_negative")
    manager_shaping: float | None = knob(
        _,
        "λ_h, LfD-HRL's shaping of the manager by the demo's (s, g) pairs (null: from algo)",
        "non_negative",
    )
    m: float | None = knob(
        _, "reachability radius in steps: subgoals within m steps of the demo are free", "non_negative"
    )
    epsilon: float = knob(_, "ε_k: the ψ-distance of k steps", "positive")
    sim_sigma_s: float = knob(_, "σ_s, the similarity kernel's width on the state", "positive")
    sim_sigma_g: float = knob(_, "σ_g, its width on the subgoal", "positive")
    sim_subgoal_weight: float = knob(
        _, "w > 1 weighs the subgoal more than the state (paper)", "non_negative"
    )
    ctrl_lookahead_correction: bool = knob(
        _, "add λΦ back to the controller's policy objective (Wiewiora 2003)"
    )
    off_policy_correction: bool = knob(_, "HIRO's relabelling of the manager's stored subgoals")
    adj_demo_trajectory: bool = knob(
        _, "the demo's trajectory labels k-step adjacency too (when a demo is used)"
    )

    @property
    def uses_demo(self) -> bool:
        """True when a demonstration term is on (η₁, λ or λ_h > 0), the demo is replayed (ForgER), sequences
        the policy (A²) or gives the options (UOF); HRL-0 and HRAC ignore any demo."""
        terms = bool(self.eta_reachability) or bool(self.shaping) or bool(self.manager_shaping)
        return terms or self.demo_replay or self.waypoint_sequenced or self.option_manager

    @property
    def option_manager(self) -> bool:
        """True when the manager picks among the demo's waypoints as options (``algo=uof``)."""
        return getattr(self, "algo", None) in OPTION_ALGOS

    @property
    def waypoint_sequenced(self) -> bool:
        """True when the demo's waypoints sequence a flat policy and no manager is learnt (``algo=a2``)."""
        return getattr(self, "algo", None) in WAYPOINT_ALGOS

    @property
    def demo_replay(self) -> bool:
        """True when the demo's transitions are replayed (``algo=forger``, ``rbrs_forger``)."""
        return getattr(self, "algo", None) in DEMO_REPLAY_ALGOS


@dataclasses.dataclass
class AdjacencyConfig:
    """ψ, the adjacency network, and its contrastive training (HRAC)."""

    adj_retrain_frames: int = knob(_, "frames of new states between ψ rounds (0: none)", "non_negative")
    adj_epochs: int = knob(_, "epochs of a ψ round", "non_negative")
    adj_lr: float = knob(_, "ψ's Adam learning rate", "positive")
    adj_batch: int = knob(_, "ψ's batch of cell pairs", "at_least_one")
    adj_margin_pos: float = knob(_, "contrastive margin of adjacent pairs", "non_negative")
    adj_margin_neg: float = knob(
        _, "contrastive margin of non-adjacent pairs (≥ adj_margin_pos)", "non_negative"
    )


@dataclasses.dataclass
class ForgERConfig:
    """ForgER's demo replay (``algo=forger``; :mod:`hrlfd.data.forger`, :mod:`hrlfd.losses.forger`)."""

    forger_pretrain_updates: int = knob(
        _,
        "imitation phase: demo-only iterations of both levels before training (ForgER: 100k)",
        "non_negative",
    )
    forger_decay_episodes: int = knob(
        _, "E: training episodes over which the agent's batch share grows to 1 (ForgER: 50)", "non_negative"
    )
    forger_min_demo_share: float = knob(
        _,
        "p_min: the demo's batch share never falls below it (ForgER: 0, the demo is then forgotten)",
        "unit_interval",
    )
    forger_bc: float = knob(_, "λ_BC, the behaviour-cloning weight on demo rows (ours)", "non_negative")
    forger_alpha: float = knob(_, "prioritized replay's α (ForgER: 0.6)", "non_negative")
    forger_beta: float = knob(_, "prioritized replay's β (ForgER: 0.4)", "non_negative")
    forger_demo_eps: float = knob(_, "priority ε of demo rows (ForgER: 1.0)", "positive")
    forger_agent_eps: float = knob(_, "priority ε of the agent's rows (ForgER: 0.001)", "positive")


@dataclasses.dataclass
class A2Config:
    """A²'s abstract demonstration and adaptive exploration (``algo=a2``; :mod:`hrlfd.transforms.waypoints`,
    :mod:`hrlfd.modules.exploration`)."""

    a2_demo_fraction: float = knob(
        _, "η: the share of episodes sequenced by the demo's waypoints (A²: 12 of every 16)", "unit_interval"
    )
    a2_eps: float = knob(_, "ε_max: uniform actions at rate ε_max(1 − sr_j) (A²: 0.2)", "unit_interval")
    a2_sigma: float = knob(
        _, "σ_max: Gaussian noise σ_max(1 − sr_j) of the action range (A²: 0.05)", "non_negative"
    )
    a2_tau: float = knob(
        _, "τ: the success rates' step towards each batch's share (A²: 0.3)", "unit_interval"
    )


@dataclasses.dataclass
class UOFConfig:
    """UOF's options over the demo's waypoints (``algo=uof``; :mod:`hrlfd.losses.uof`,
    :mod:`hrlfd.modules.options`)."""

    uof_option_steps: int = knob(
        _,
        "an option times out after this many steps (ours: 2k, slack between the demo's waypoints)",
        "at_least_one",
    )

    uof_demo_fraction: float = knob(
        _,
        "η: the share of episodes following the demonstrated option order (UOF: 12 of every 16)",
        "unit_interval",
    )
    uof_gamma: float = knob(_, "γ of the option values, per primitive step (UOF: 0.98)", "unit_interval")
    uof_lr: float = knob(_, "the option values' learning rate (UOF: 0.001)", "positive")
    uof_tau: float = knob(_, "Polyak rate of their targets (UOF: 0.1)", "unit_interval")
    uof_batch: int = knob(_, "their batch (UOF: 128)", "at_least_one")
    uof_buffer: int = knob(_, "their buffer, in primitive steps (UOF: 10⁶)", "at_least_one")
    uof_updates_per_episode: float = knob(
        _, "their updates per 'max_steps' frames (UOF: 40 per 16)", "non_negative"
    )
    uof_eps_start: float = knob(_, "ε-greedy over options at the start (UOF: 1)", "unit_interval")
    uof_eps_end: float = knob(_, "… at the end (UOF: 0.02)", "unit_interval")
    uof_eps_decay_episodes: float = knob(
        _,
        "its exponential decay constant, in episodes (UOF: 30000; ours: scaled to the budget)",
        "non_negative",
    )
    uof_aaes_eps: float = knob(
        _, "AAES ε_max: uniform actions at ε_max(1 − sr_o) (UOF: 0.2)", "unit_interval"
    )
    uof_aaes_tau: float = knob(_, "AAES τ: sr_o ← (1 − τ)sr_o + τ·share (UOF: 0.05)", "unit_interval")


@dataclasses.dataclass
class ManagerConfig:
    """The manager's TD3."""

    man_lr_actor: float = knob(_, "manager actor's learning rate", "positive")
    man_lr_critic: float = knob(_, "manager critics' learning rate", "positive")
    man_gamma: float = knob(_, "the manager's discount per segment", "unit_interval")
    man_tau: float = knob(_, "Polyak rate of the manager's target networks", "unit_interval")
    man_batch: int = knob(_, "manager batch", "at_least_one")
    man_buffer: int = knob(_, "high-level replay buffer capacity", "at_least_one")
    man_noise: float | None = knob(_, "std of the manager's exploration noise", "non_negative")


@dataclasses.dataclass
class AgentConfig(
    UOFConfig, A2Config, ForgERConfig, ManagerConfig, AdjacencyConfig, HierarchyConfig, RunConfig
):
    """Every shared section of a two-level agent's config; each family's schema adds its own keys."""


def validate_common(cfg: Any, loggers: tuple[str, ...], devices: tuple[str, ...]) -> None:
    """The checks every recipe's config shares: the algo preset, every knob's range, the run keys, the demo."""
    apply_algo_preset(cfg)
    check_knobs(cfg)
    require_run_keys(cfg, loggers, devices)
    if cfg.uses_demo:
        require(cfg.demo is not None, f"algo={cfg.algo} uses the demonstration: set demo=<name or path>")
