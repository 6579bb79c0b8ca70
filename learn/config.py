"""Training configuration: one YAML file, every knob documented, unknown keys rejected.

Sections: ``net`` (learn.nets.NetConfig), ``learner`` (learn.learner.LearnerConfig),
``search`` (search.SearchConfig), ``selfplay`` and ``train`` (below). A key the dataclasses do
not know is an error naming it, so a typo never silently falls back to a default.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import yaml

from learn.learner import LearnerConfig
from learn.nets import NetConfig
from ninepool_ti import ConfigError
from search import SearchConfig


@dataclass
class SelfPlayConfig:
    """How the self-play workers play the run-out protocol."""

    noise: str = "fastfiz"
    """Execution noise of the shots played ("fastfiz", "fastfiz*0.5", "none"). Under noise the
    planner re-ranks its best candidates by noisy replays (``ninepool_ti.agents.for_noise``)."""
    replay_tuples: int = 0
    """Beyond the paper: tuples taken from the search's noisy replays, per tried root macro
    (the first ``replay_tuples`` replays of its best candidate), besides the shot played;
    0 = only the shot played (the paper). Needs noise."""
    workers: int = 0
    """Self-play workers: spawned processes (local backend; 0 plays in the training process)
    or Ray actors (ray backend; 0 = as many as the cluster's CPUs hold)."""
    worker_cpus: int = 1
    """CPU threads of each worker (Taichi's ``cpu_max_num_threads`` and torch's threads; on
    Ray also the actor's ``num_cpus``)."""
    worker_gpus: float = 0.0
    """GPUs reserved by each Ray actor (fractions allowed); an actor holding one simulates on
    CUDA. The local backend ignores it."""
    max_macros: int = 8
    """Macros kept in Omega(s) (easiest first), at the root and for next states."""
    games_per_iteration: int = 8
    """Games played between two rounds of updates."""
    max_shots: int = 40
    """Safety cap on shots per game."""
    sweep: bool = False
    """Where Omega(s) holds only safeties, add the pots a simulated sweep of cue directions
    finds (ninepool_ti.game.omega.sweep; beyond the paper). Pair with ``search.mean_first``."""
    exploration_macro_eps: float = 0.0
    """Probability of playing a random macro of Omega(s) (with the search's micro) instead of
    A*, for exploration beyond the tree's own; 0 is the paper."""


@dataclass
class TrainLoopConfig:
    """The outer loop: self-play <-> updates, evaluation, checkpoints."""

    iterations: int = 1000
    """Self-play/update rounds to run (the run stops early at ``time_budget_s``)."""
    time_budget_s: float = 0.0
    """Wall-clock budget in seconds; 0 = none."""
    updates_per_iteration: int = 32
    """Adam steps after each round of self-play."""
    warmup_tuples: int = 64
    """No updates until the replay holds this many tuples."""
    replay_capacity: int = 200_000
    """The latest N tuples kept (the paper: 200,000)."""
    eval_every: int = 0
    """Run the held-out evaluation every this many iterations (0: only at the end)."""
    eval_games: int = 50
    """Games of the periodic and final evaluation."""
    eval_seed: int = 1_000_003
    """Seed of the held-out evaluation games (never used for self-play)."""
    compare_mcts: bool = False
    """Also evaluate the pure-search ``mcts`` player on the same held-out games (Fig. 6)."""
    checkpoint_every: int = 1
    """Write the checkpoint every this many iterations (atomic; resume restarts there)."""
    seed: int = 0
    """Seed of self-play games, sampling and network initialisation."""
    device: str = "auto"
    """torch device: auto (cuda if available), cpu or cuda."""
    threads: int = 0
    """torch CPU threads (0: torch's default)."""
    backend: str = "local"
    """Where self-play runs: "local" (spawned processes, the default) or "ray" (actors on a
    Ray cluster; ``pip install ninepool[ray]``). Same seed and worker count, same run."""
    address: str = ""
    """Ray only: the cluster to join ("auto", "ray://host:10001"); empty starts a local
    Ray instance on this machine."""
    max_learner_restarts: int = 3
    """Ray only: times a dead learner actor is recreated from its checkpoint before the run
    gives up."""


@dataclass
class TrainConfig:
    name: str = "run"
    net: NetConfig = field(default_factory=NetConfig)
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    search: SearchConfig = field(default_factory=SearchConfig)
    selfplay: SelfPlayConfig = field(default_factory=SelfPlayConfig)
    train: TrainLoopConfig = field(default_factory=TrainLoopConfig)

    def to_dict(self) -> dict:
        d = {"name": self.name}
        for sec in ("net", "learner", "search", "selfplay", "train"):
            obj = getattr(self, sec)
            d[sec] = obj.to_dict() if hasattr(obj, "to_dict") else _plain(dataclasses.asdict(obj))
        return d


def _plain(d):
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


SECTIONS = {
    "net": NetConfig,
    "learner": LearnerConfig,
    "search": SearchConfig,
    "selfplay": SelfPlayConfig,
    "train": TrainLoopConfig,
}


CHOICES = {"train": {"backend": ("local", "ray"), "device": ("auto", "cpu", "cuda")}}


def from_dict(d: dict, source: str = "config") -> TrainConfig:
    """Build a TrainConfig, rejecting unknown sections and keys by name."""
    if not isinstance(d, dict):
        raise ConfigError(f"{source}: the top level must be a mapping of sections")
    unknown = sorted(set(d) - set(SECTIONS) - {"name"})
    if unknown:
        raise ConfigError(f"{source}: unknown section(s) {unknown}; known: {sorted(SECTIONS)}")
    kw = {"name": str(d.get("name", "run"))}
    for sec, cls in SECTIONS.items():
        vals = d.get(sec) or {}
        if not isinstance(vals, dict):
            raise ConfigError(f"{source}: section {sec!r} must be a mapping")
        fields = {f.name: f for f in dataclasses.fields(cls)}
        bad = sorted(set(vals) - set(fields))
        if bad:
            raise ConfigError(
                f"{source}: unknown key {sec}.{bad[0]}"
                + (f" (and {bad[1:]})" if bad[1:] else "")
                + f"; known keys of {sec}: {sorted(fields)}"
            )
        choices = CHOICES.get(sec, {})
        for k, v in vals.items():
            default = fields[k].default
            if isinstance(default, (int, float)) and not isinstance(default, bool):
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise ConfigError(f"{source}: {sec}.{k} must be a number, got {v!r}")
            if isinstance(default, bool) and not isinstance(v, bool):
                raise ConfigError(f"{source}: {sec}.{k} must be true or false, got {v!r}")
            if k in choices and v not in choices[k]:
                raise ConfigError(f"{source}: {sec}.{k} must be one of {choices[k]}, got {v!r}")
        try:
            kw[sec] = cls(**vals)
        except (TypeError, ValueError) as e:
            raise ConfigError(f"{source}: section {sec}: {e}") from None
    return TrainConfig(**kw)


def load(path: str, overrides=()) -> TrainConfig:
    """A config file, with ``overrides`` ["section.key=value", ...] (values parsed as YAML)."""
    try:
        with open(path) as f:
            d = yaml.safe_load(f) or {}
    except FileNotFoundError:
        raise ConfigError(f"no such config file: {path}") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"{path} is not valid YAML: {e}") from None
    return from_dict(apply_overrides(d, overrides, path), path)


def apply_overrides(d: dict, overrides, source: str = "config") -> dict:
    """``d`` (a config as a dict) with ["section.key=value", ...] applied (values as YAML)."""
    for item in overrides:
        key, sep, value = item.partition("=")
        sec, dot, name = key.partition(".")
        if not sep or not dot or not sec or not name:
            raise ConfigError(f"--set wants section.key=value, not {item!r}")
        if not isinstance(d.get(sec, {}), dict):
            raise ConfigError(f"{source}: section {sec!r} must be a mapping")
        d.setdefault(sec, {})[name] = yaml.safe_load(value)
    return d


def dump(cfg: TrainConfig, path: str) -> None:
    with open(path, "w") as f:
        yaml.safe_dump(cfg.to_dict(), f, sort_keys=False)
