"""Training configuration: one YAML file, every knob documented, unknown keys rejected.

Sections: ``net`` (learn.nets.NetConfig), ``learner`` (learn.learner.LearnerConfig),
``search`` (search.SearchConfig), ``selfplay`` and ``train`` (below). A key the dataclasses do
not know is an error naming it, so a typo never silently falls back to a default; so is a value
of the wrong type (an integer key given 2.5), a number out of its range (``RANGES``) or an
unknown noise model, when the file is loaded, before any work.

Configs ship with the package (the ``configs`` folder, installed as data): ``find("cpu")``
resolves a name or a path, ``shipped()`` lists them. ``RESUMABLE`` names the keys a resumed
run may change.
"""

from __future__ import annotations

import dataclasses
import glob
import importlib.util
import math
import os
import typing
from dataclasses import dataclass, field

import numpy as np
import yaml

from learn.learner import BOOTSTRAPS, LearnerConfig, atomic_write
from learn.nets import Q_RESIDUAL_FORMS, NetConfig
from ninepool_ti import ConfigError, get_noise
from ninepool_ti.agents.planner import EXPLORE_MAX
from ninepool_ti.game.features import N_PLANES, H, W
from ninepool_ti.game.value import load_value
from ninepool_ti.io import read_text
from ninepool_ti.physics.noise import SEED_MAX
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
    value_targets: bool = False
    """Beyond the paper: for each tried root macro among the re-ranked candidates, one tuple
    whose Q target is the search's own value of its best candidate (the mean of
    r + gamma * max Q(s', .) over its noisy replays), besides the tuples above. Stored as a
    terminal tuple whose reward is that value, so the learner does not bootstrap it (an update
    on it needs no next-state pass); its bootstrap is the net at self-play time. Needs noise.
    Not measured yet (docs/learning.md)."""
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
    side_by_side: int = 1
    """Games of an iteration played side by side in the training process (``workers: 0``;
    ``ninepool_ti.game.play_runs``): their searches' calls are merged, so each round is one
    ``simulate_shots`` launch and one network pass for all of them (``search.run_batch``);
    1 = one game after another. The same
    games, tuple for tuple, where the net's Q is exactly the prior (``net.q_residual_scale: 0``,
    an untrained residual net); with a learned Q the merged network passes round differently
    (float32), so games may differ in the last bits."""
    max_shots: int = 40
    """Safety cap on shots per game."""
    sweep: bool = False
    """Where Omega(s) holds only safeties, add the pots a simulated sweep of cue directions
    finds (ninepool_ti.game.omega.sweep; beyond the paper). Pair with ``search.mean_first``."""
    explore: float = 0.0
    """The self-play search's exploration scale around pi(s, A) (the agents' ``explore``:
    ``MICRO_SIGMA`` times this); 0 = the planners' default, ``NOISY_EXPLORE`` (2) under noise
    and 1 without."""
    exploration_macro_eps: float = 0.0
    """Probability of playing a random macro of Omega(s) (with the search's micro) instead of
    A*, for exploration beyond the tree's own; 0 is the paper."""
    value: str = "none"
    """Beyond the paper: the run-out value V(s) the self-play search values its trials' next
    states by, 2 V(s') - 1 instead of max Q(s', .) (the players' ``value`` option,
    ``ninepool_ti.game.value``): "none", "runout" (the shipped model) or a model file from
    ``ninepool fit-value``. The net then runs on the roots' states only. Pair with
    ``learner.bootstrap: value`` so that Q learns toward the same values."""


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
    init_from: str = ""
    """Start the nets from these weights instead of a random initialisation (fine-tuning): a
    training checkpoint (``runs/NAME/ckpt.pt``), a weights file, or "shipped" (the weights that
    ship with the package). Its network must have this config's ``net`` shape. The optimizer,
    replay and counters start fresh; the file's SHA-256 goes into the checkpoint and
    ``summary.json``. Empty: a random initialisation (the paper)."""
    device: str = "auto"
    """torch device: auto (cuda if available), cpu or cuda."""
    threads: int = 0
    """torch CPU threads (0: torch's default)."""
    async_updates: bool = False
    """Beyond the paper: take the Adam steps in a spawned learner process while self-play
    plays (``learn/async_learner.py``), at most ``updates_per_iteration`` for each iteration
    played; self-play takes the learner's latest weights at each iteration's start. False: the
    paper's loop, self-play and updates in turn. Local backend only; a run is then not
    reproducible step for step (the steps between two iterations depend on timing)."""
    learner_threads: int = 1
    """``async_updates`` only: torch CPU threads of the learner process."""
    learner_priority: str = "idle"
    """``async_updates`` only: the learner process's CPU priority. "idle" (Linux's
    ``SCHED_IDLE``; elsewhere ``nice`` 19): it runs only on the cycles self-play leaves idle,
    so self-play keeps its speed and the learner takes what is left (on a CPU whose cores
    self-play keeps busy, few steps). "normal": an equal share, for a machine with cores or
    a GPU to spare for the learner."""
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


CHOICES = {
    "net": {"q_residual_form": Q_RESIDUAL_FORMS},
    "learner": {"bootstrap": BOOTSTRAPS},
    "train": {
        "backend": ("local", "ray"),
        "device": ("auto", "cpu", "cuda"),
        "learner_priority": ("idle", "normal"),
    },
}


def _at_least(lo):
    return (f">= {lo}", lambda v: v >= lo)


def _between(lo, hi):
    return (f"in [{lo}, {hi}]", lambda v: lo <= v <= hi)


_SEED = ("in [0, 2**64)", lambda v: 0 <= v <= SEED_MAX)
# Sizes past these would not fit this or any workstation's memory (the replay keeps about 70
# bytes a tuple; a batch is drawn from the replay): one line at load, not an allocation
# error minutes into a run that its checkpoint then repeats on every resume.
MAX_REPLAY = 10**8
MAX_BATCH = 65536
MAX_CHANNELS = 4096
MAX_DENSE = 65536
MAX_DENSE_WEIGHTS = 2**28  # the dense layer's weights: 1 GiB of float32
_POSITIVE = ("> 0", lambda v: v > 0)
_UNIT = ("in [0, 1]", lambda v: 0 <= v <= 1)
_BETA = ("in [0, 1)", lambda v: 0 <= v < 1)

# Allowed values of the numbers of the learn sections, checked when a config is loaded (a bad
# value fails at once, not minutes into a run). A tuple's entries are checked one by one;
# ``search`` checks its own ranges (search.SearchConfig).
RANGES = {
    "net.channels": _between(1, MAX_CHANNELS),
    "net.kernels": _at_least(1),
    "net.strides": _at_least(1),
    "net.dense": _between(1, MAX_DENSE),
    "net.q_residual_scale": _at_least(0),
    "net.q_prior_sigma_deg": _POSITIVE,
    "net.head_init_scale": _at_least(0),
    "learner.lr": _POSITIVE,
    "learner.betas": _BETA,
    "learner.eps": _POSITIVE,
    "learner.batch": _between(1, MAX_BATCH),
    "learner.gamma": _UNIT,
    "learner.target_update": _at_least(0),
    "learner.grad_clip": _POSITIVE,
    "learner.max_next_macros": _at_least(1),
    "selfplay.replay_tuples": _at_least(0),
    "selfplay.workers": _at_least(0),
    "selfplay.worker_cpus": _at_least(1),
    "selfplay.worker_gpus": _at_least(0),
    "selfplay.max_macros": _at_least(1),
    "selfplay.games_per_iteration": _at_least(1),
    "selfplay.side_by_side": _at_least(1),
    "selfplay.max_shots": _at_least(1),
    "selfplay.exploration_macro_eps": _UNIT,
    "selfplay.explore": (
        f"in [0, {EXPLORE_MAX:g}] (0: the agent's default)",
        lambda v: 0 <= v <= EXPLORE_MAX,
    ),
    "train.iterations": _at_least(1),
    "train.time_budget_s": _at_least(0),
    "train.updates_per_iteration": _at_least(0),
    "train.warmup_tuples": _at_least(0),
    "train.replay_capacity": _between(1, MAX_REPLAY),
    "train.eval_every": _at_least(0),
    "train.eval_games": _at_least(0),
    "train.eval_seed": _SEED,
    "train.checkpoint_every": _at_least(1),
    "train.seed": _SEED,
    "train.threads": _at_least(0),
    "train.learner_threads": _at_least(1),
    "train.max_learner_restarts": _at_least(0),
}


def _coerce(key: str, hint, v, source: str):
    """``v`` as the field's type ``hint`` (an int field takes 3 or 3.0, never 2.5; numbers
    are finite; a tuple field takes a list), or a ConfigError naming ``key``."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Union:
        if v is None and type(None) in args:
            return None
        return _coerce(key, next(a for a in args if a is not type(None)), v, source)
    if origin in (tuple, list):
        if not isinstance(v, (list, tuple)):
            raise ConfigError(f"{source}: {key} must be a list, got {v!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            args = (args[0],) * len(v)
        elif args and len(args) != len(v):
            raise ConfigError(f"{source}: {key} needs {len(args)} values, got {v!r}")
        return tuple(_coerce(f"{key}[{i}]", a, x, source) for i, (a, x) in enumerate(zip(args, v)))
    if hint is bool:
        if not isinstance(v, bool):
            raise ConfigError(f"{source}: {key} must be true or false, got {v!r}")
        return v
    if hint in (int, float):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            kind = "a whole number" if hint is int else "a number"
            raise ConfigError(f"{source}: {key} must be {kind}, got {v!r}")
        if not math.isfinite(v):
            raise ConfigError(f"{source}: {key} must be a finite number, got {v!r}")
        if hint is int:
            if v != int(v):
                raise ConfigError(f"{source}: {key} must be a whole number, got {v!r}")
            return int(v)
        return float(v)
    if hint is str and not isinstance(v, str):
        raise ConfigError(f"{source}: {key} must be a string, got {v!r}")
    return v


def _check_range(key: str, v, source: str) -> None:
    if key not in RANGES or v is None:
        return
    text, ok = RANGES[key]
    for x in v if isinstance(v, tuple) else (v,):
        if not ok(x):
            raise ConfigError(f"{source}: {key} must be {text}, got {_show(v)}")


def _show(v):
    return list(v) if isinstance(v, tuple) else v


def _check_noise(spec, source: str) -> None:
    """``selfplay.noise`` must name a noise model with finite, non-negative spreads."""
    try:
        model = get_noise(spec)
    except ConfigError as e:
        raise ConfigError(f"{source}: selfplay.noise: {e}") from None
    if not (np.all(np.isfinite(model.sigmas)) and np.all(model.sigmas >= 0)):
        raise ConfigError(
            f"{source}: selfplay.noise {spec!r} must scale the noise by a finite number >= 0"
        )


def _check_value(spec: str, key: str, source: str) -> None:
    """A run-out value option must be "none", "runout" or a readable model file."""
    try:
        load_value(spec)
    except ConfigError as e:
        raise ConfigError(f"{source}: {key}: {e}") from None


def _check_net(net: NetConfig, source: str) -> None:
    """The net reads the planes the features draw; each convolution's kernel fits the map it
    reads and its stride skips no pixel; the dense layer fits in memory."""
    want = {"in_planes": N_PLANES, "height": H, "width": W}
    for k, v in want.items():
        if getattr(net, k) != v:
            raise ConfigError(
                f"{source}: net.{k} must be {v} (the feature planes are {N_PLANES} x {H} x {W}),"
                f" got {getattr(net, k)}"
            )
    n = len(net.channels)
    if not n or len(net.kernels) != n or len(net.strides) != n:
        raise ConfigError(
            f"{source}: net.channels, net.kernels and net.strides need one entry per "
            f"convolution, got {len(net.channels)}, {len(net.kernels)} and {len(net.strides)}"
        )
    h, w = net.height, net.width
    for i, ((_, oh, ow), k, st) in enumerate(zip(net.conv_shapes(), net.kernels, net.strides)):
        if k > min(h, w):
            raise ConfigError(
                f"{source}: net.kernels[{i}] is {k}, larger than the {h} x {w} map it reads"
            )
        if st > k:
            raise ConfigError(
                f"{source}: net.strides[{i}] is {st}, above its kernel {k}: pixels between "
                "the kernel's steps would never be read"
            )
        h, w = oh, ow
    if net.flat_size * net.dense > MAX_DENSE_WEIGHTS:
        raise ConfigError(
            f"{source}: the dense layer would hold {net.flat_size} x {net.dense} weights, above "
            f"{MAX_DENSE_WEIGHTS} (1 GiB): fewer channels, a smaller net.dense or larger strides"
        )


def from_dict(d: dict, source: str = "config") -> TrainConfig:
    """Build a TrainConfig, rejecting unknown sections and keys by name, values of the wrong
    type and numbers out of range (``RANGES``), and an unknown noise model."""
    if not isinstance(d, dict):
        raise ConfigError(f"{source}: the top level must be a mapping of sections")
    unknown = sorted(set(d) - set(SECTIONS) - {"name"}, key=str)
    if unknown:
        raise ConfigError(f"{source}: unknown section(s) {unknown}; known: {sorted(SECTIONS)}")
    kw = {"name": str(d.get("name", "run"))}
    for sec, cls in SECTIONS.items():
        vals = d.get(sec) or {}
        if not isinstance(vals, dict):
            raise ConfigError(f"{source}: section {sec!r} must be a mapping")
        fields = {f.name: f for f in dataclasses.fields(cls)}
        bad = sorted(set(vals) - set(fields), key=str)
        if bad:
            raise ConfigError(
                f"{source}: unknown key {sec}.{bad[0]}"
                + (f" (and {bad[1:]})" if bad[1:] else "")
                + f"; known keys of {sec}: {sorted(fields)}"
            )
        hints = typing.get_type_hints(cls)
        choices = CHOICES.get(sec, {})
        clean = {}
        for k, v in vals.items():
            key = f"{sec}.{k}"
            v = _coerce(key, hints.get(k), v, source)
            if k in choices and v not in choices[k]:
                raise ConfigError(f"{source}: {key} must be one of {choices[k]}, got {v!r}")
            _check_range(key, v, source)
            clean[k] = v
        try:
            kw[sec] = cls(**clean)
        except (TypeError, ValueError) as e:
            raise ConfigError(f"{source}: section {sec}: {e}") from None
    _check_net(kw["net"], source)
    if kw["learner"].batch > kw["train"].replay_capacity:
        raise ConfigError(
            f"{source}: learner.batch ({kw['learner'].batch}) is drawn from the replay and must"
            f" not exceed train.replay_capacity ({kw['train'].replay_capacity})"
        )
    _check_noise(kw["selfplay"].noise, source)
    _check_value(kw["selfplay"].value, "selfplay.value", source)
    if kw["learner"].bootstrap == "value":
        _check_value(kw["learner"].value, "learner.value", source)
    if kw["train"].async_updates and kw["train"].backend == "ray":
        raise ConfigError(
            f"{source}: train.async_updates runs the learner beside local self-play; "
            "the ray backend steps its learner actor in turns (set one or the other)"
        )
    return TrainConfig(**kw)


# --- where configs are found ------------------------------------------------------------------


def shipped() -> dict:
    """The configs shipped with ninepool, name -> path: the YAML files of the ``configs``
    package (installed data), or of the ``configs`` folder beside ``learn`` in a source tree
    whose editable install predates that package."""
    folders = []
    spec = importlib.util.find_spec("configs")
    if spec is not None and spec.submodule_search_locations:
        folders += list(spec.submodule_search_locations)
    folders.append(os.path.join(os.path.dirname(os.path.dirname(__file__)), "configs"))
    for folder in folders:
        names = sorted(glob.glob(os.path.join(folder, "*.yaml")))
        if names:
            return {os.path.basename(p)[: -len(".yaml")]: p for p in names}
    return {}


def find(spec: str) -> str:
    """The YAML file ``--config spec`` means: a file path, or the name of a shipped config
    ("cpu", "cpu.yaml"). A directory or an unknown name is a ConfigError listing the names."""
    names = shipped()
    listing = ", ".join(names) or "none found"
    if os.path.isdir(spec):
        raise ConfigError(f"--config {spec} is a directory, not a YAML file (shipped: {listing})")
    if os.path.isfile(spec):
        return spec
    name = spec[: -len(".yaml")] if spec.endswith(".yaml") else spec
    if "/" not in spec and os.sep not in spec and name in names:
        return names[name]
    raise ConfigError(f"--config {spec}: no such file, nor a shipped config (shipped: {listing})")


def load(path: str, overrides=()) -> TrainConfig:
    """A config file, with ``overrides`` ["section.key=value", ...] (values parsed as YAML)."""
    text = read_text(path, "YAML config file", ConfigError)
    try:
        d = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"{path} is not valid YAML: {_one_line(e)}") from None
    if d is None:  # empty, or comments only: most likely a file cut short, not "all defaults"
        raise ConfigError(
            f"{path} holds no settings (empty or comments only); start from a shipped config, "
            f"e.g. --config cpu, and change it with --set section.key=value"
        )
    source = f"{path} with --set" if overrides else path
    return from_dict(apply_overrides(d, overrides, path), source)


def _one_line(e) -> str:
    return " ".join(str(e).split())


def apply_overrides(d: dict, overrides, source: str = "config") -> dict:
    """``d`` (a config as a dict) with ["section.key=value", ...] applied (values as YAML)."""
    if not isinstance(d, dict):
        raise ConfigError(f"{source}: the top level must be a mapping of sections")
    for item in overrides:
        key, sep, value = item.partition("=")
        sec, dot, name = key.partition(".")
        if sep and not value.strip():
            raise ConfigError(f"--set {item}: no value after '='")
        if sep and key == "name":  # the run's name, the one top-level key
            d["name"] = value
            continue
        if not sep or not dot or not sec or not name:
            raise ConfigError(f"--set wants section.key=value (or name=NAME), not {item!r}")
        if not isinstance(d.get(sec, {}), dict):
            raise ConfigError(f"{source}: section {sec!r} must be a mapping")
        try:
            parsed = yaml.safe_load(value)
        except yaml.YAMLError:
            raise ConfigError(f"--set {item}: the value is not valid YAML") from None
        if d.get(sec) is None:
            d[sec] = {}
        d[sec][name] = parsed
    return d


# --- what a resumed run may change ------------------------------------------------------------

RESUMABLE = (
    "name",
    "train.iterations",
    "train.time_budget_s",
    "train.eval_every",
    "train.eval_games",
    "train.eval_seed",
    "train.compare_mcts",
    "train.checkpoint_every",
    "train.device",
    "train.threads",
    "train.learner_threads",
    "train.learner_priority",
    "train.backend",
    "train.address",
    "train.max_learner_restarts",
    "selfplay.workers",
    "selfplay.worker_cpus",
    "selfplay.worker_gpus",
)
"""Keys that ``--resume`` may change: when the run stops, its evaluation and checkpoint
interval, and where it runs (game g stays a function of the seed, g and the weights). Every
other key shapes the games, the replay or the updates, and keeps its value for the whole
run."""


def flat(cfg: TrainConfig) -> dict:
    """{"name": ..., "section.key": value} (lists for tuples), the keys ``RESUMABLE`` names."""
    out = {"name": cfg.name}
    for sec, vals in cfg.to_dict().items():
        if isinstance(vals, dict):
            out.update({f"{sec}.{k}": _show(v) for k, v in vals.items()})
    return out


def resume_changes(saved: TrainConfig, wanted: TrainConfig) -> dict:
    """{key: [saved value, wanted value]} for every key that differs, all of them in
    ``RESUMABLE``; a ConfigError names the first key that may not change."""
    a, b = flat(saved), flat(wanted)
    changed = [k for k in b if a.get(k) != b[k]]
    for k in changed:
        if k not in RESUMABLE:
            raise ConfigError(
                f"--resume: {k} is {a.get(k)!r} in the run and {b[k]!r} now, and cannot change "
                "in a resumed run (start a new one); a resume may change only "
                + ", ".join(RESUMABLE)
            )
    return {k: [a.get(k), b[k]] for k in changed}


def dump(cfg: TrainConfig, path: str, changes=()) -> None:
    """Write ``cfg`` as YAML (atomically), headed by the changes resumed runs made
    (``changes``: [{"iteration": n, "changes": {key: [old, new]}}, ...]) as comments."""
    lines = []
    if changes:
        lines.append("# Changed by --resume (at iteration: key old -> new):")
        for c in changes:
            for k, (old, new) in c["changes"].items():
                lines.append(f"#   {c['iteration']}: {k} {old!r} -> {new!r}")
    text = "".join(x + "\n" for x in lines) + yaml.safe_dump(cfg.to_dict(), sort_keys=False)
    atomic_write(path, text.encode())
