"""The trained player ``rl``: the planner with the learned Q and pi (``NetEvaluator``).

Registered with ``ninepool_ti``'s agent registry through the ``ninepool.agents`` entry point.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import torch

from learn import weights
from learn.config import from_dict
from learn.learner import read_checkpoint
from learn.net_evaluator import NetEvaluator
from learn.nets import build_net, check_device, repeatable_on
from ninepool_ti import ConfigError
from ninepool_ti.agents import MCTSAgent, PlannerAgent, for_noise, halving_for, placement_for
from ninepool_ti.physics import is_noisy
from search import SearchConfig


def load_player(checkpoint: str, device: str = "cpu"):
    """(net, TrainConfig) from a training checkpoint (``runs/NAME/ckpt.pt``) or a weights
    file (``learn.weights``)."""
    if not os.path.exists(checkpoint):
        raise ConfigError(f"no such checkpoint: {checkpoint}")
    payload = weights.read_if_weights(checkpoint, device)
    if payload is not None:
        net = build_net(payload["net_config"])
        net.load_state_dict(payload["net"])
        return net.to(device).eval(), from_dict(payload["config"], checkpoint)
    try:
        ck = read_checkpoint(checkpoint, map_location=device)
    except ConfigError:  # already one line naming the file
        raise
    except Exception as e:  # a truncated or foreign file
        raise ConfigError(f"cannot read checkpoint {checkpoint}: {e}") from None
    cfg = from_dict(ck["extra"]["config"], checkpoint)
    net = build_net(ck["net_config"])
    net.load_state_dict(ck["learner"]["net"])
    net.to(device).eval()
    return net, cfg


class RLAgent(PlannerAgent):
    """``checkpoint``: a training checkpoint or weights file (default: the weights that ship
    with the package, ``learn.weights.DEFAULT``); or pass ``net`` and ``search`` directly.

    Under execution noise the search re-ranks its best candidates by noisy replays
    (``ninepool_ti.agents.planner.for_noise``), as ``mcts`` does. ``budget``: the search
    settings of a player loaded from a file: ``"mcts"`` (the default there) the ``mcts``
    player's (``MCTSAgent``'s search config, Omega(s) size and sweeps), so the two
    differ only in their Q and pi; ``"checkpoint"`` the ones it was trained with (a smaller
    search in ``cpu.yaml``). Given ``net`` and ``search`` (self-play, the training run's own
    evaluation) the player searches with ``search``. ``batch_size``, ``max_steps``,
    ``max_trials`` (-1: no cap), ``max_macros`` and ``robust`` (when not 0) and
    ``robust_halving`` (when given; 0 turns it off) then replace single settings:
    ``rl:budget=checkpoint,max_steps=200``. ``explore`` scales
    the trials' exploration around pi(s, A) (1: the paper's scales; below 1 the search stays
    nearer the learned micro; by default ``NOISY_EXPLORE`` under noise, 1 without, as for ``mcts``).
    ``value``: the value of the positions a trial leaves (``ninepool_ti.game.value``):
    ``"runout"`` the fitted run-out value that ships, ``"none"`` the net's max Q, or a model
    file; by default ``runout`` for a player loaded from a file (the shipped weights or
    ``checkpoint``) under noise (28.3% against 20.0% without it on 1,000 paired games under
    fastfiz, docs/learning.md), ``none`` without noise (not measured there) and given ``net``
    (self-play and the training run's own evaluation). ``placement``: with ball in hand after
    the break, the spots searched (``ninepool_ti.agents.planner.placement_for``; by default
    ``NOISY_PLACEMENT`` under noise, the straight-in rule without it and in self-play).
    """

    name = "rl"
    plans_for_noise = True
    python_only = ("net", "search")  # objects, not spec values (make_agent refuses them there)

    def __init__(
        self,
        checkpoint: str | None = None,
        net=None,
        search: SearchConfig | None = None,
        noise=None,
        max_macros: int = 0,
        device: str = "cpu",
        sweep: bool = False,
        batch_size: int = 0,
        max_steps: int = 0,
        robust: int = 0,
        robust_halving: int | None = None,
        max_trials: int = 0,
        budget: str = "",
        explore: float | None = None,
        value: str = "",
        placement: int | None = None,
    ):
        if not value:  # from a file under noise: the run-out value (fitted under fastfiz)
            value = "runout" if net is None and is_noisy(noise) else "none"
        if budget not in ("", "mcts", "checkpoint"):
            raise ConfigError(
                f"agent 'rl' option 'budget' must be 'mcts' or 'checkpoint', not {budget!r}"
            )
        # None: the budget's (mcts's halves under noise); a number (0: none) replaces it.
        halving = None if robust_halving is None else halving_for("rl", robust_halving, noise)
        for key, count in (
            ("batch_size", batch_size),
            ("max_steps", max_steps),
            ("robust", robust),
            ("robust_halving", halving or 0),
            ("max_macros", max_macros),
        ):
            if count < 0:
                raise ConfigError(f"agent 'rl' option {key!r} must be >= 0, not {count}")
        check_device(device, "agent 'rl' option 'device'")
        repeatable_on(device)
        if max_trials < -1:
            raise ConfigError(f"agent 'rl' option 'max_trials' must be >= -1, not {max_trials}")
        asked_macros = max_macros
        if net is None:
            if checkpoint is None:
                checkpoint = weights.DEFAULT
                if not os.path.exists(checkpoint):
                    raise ConfigError(
                        "no shipped weights in this install: give --checkpoint runs/NAME/ckpt.pt"
                    )
            net, cfg = load_player(checkpoint, device)
            budget = budget or ("checkpoint" if search is not None else "mcts")
            search = search or cfg.search
            max_macros = max_macros or cfg.selfplay.max_macros
            sweep = cfg.selfplay.sweep
        search = search or SearchConfig(batch_size=16)
        if budget == "mcts":  # the mcts player's own settings, read from it
            mcts = MCTSAgent(noise=noise)
            search, sweep = mcts.config, mcts.sweep
            max_macros = asked_macros or mcts.max_macros
        change = {
            "batch_size": batch_size,
            "max_steps": max_steps,
            "robust": robust,
        }
        search = dataclasses.replace(search, **{k: v for k, v in change.items() if v})
        if halving is not None:
            search = dataclasses.replace(search, robust_halving=halving)
        if max_trials:
            search = dataclasses.replace(search, max_trials=None if max_trials < 0 else max_trials)
        super().__init__(
            for_noise(search, noise),
            noise,
            max_macros or 8,
            sweep,
            explore=explore,
            value=value,
            placement=placement_for("rl", placement, noise),
        )
        self.net = net
        self.device = device
        self.explore_eps = 0.0  # self-play: chance of a random macro of Omega(s) instead of A*
        self._ev = None

    @classmethod
    def from_config(cls, net, cfg, noise=None, device: str = "cpu") -> "RLAgent":
        """The player a training config describes (its search, Omega(s) size and sweeps)."""
        sp = cfg.selfplay
        return cls(
            net=net,
            search=cfg.search,
            noise=noise,
            max_macros=sp.max_macros,
            device=device,
            sweep=sp.sweep,
            explore=sp.explore or None,
            value=sp.value,
            placement=0,  # self-play places by the straight-in rule: its throughput as before
        )

    def evaluator_for(self, table):
        if self._ev is None or self._ev.table is not table:
            self._ev = NetEvaluator(self.net, table)
        return self._ev

    def plan(self, state, table, rng):
        with torch.no_grad():
            return super().plan(state, table, rng)

    def decide(self, state, table, rng):
        with torch.no_grad():
            return super().decide(state, table, rng)

    # decide_steps (games side by side) runs no torch.no_grad of its own: a context entered in
    # one of several interleaved generators would be left by another. NetEvaluator's passes
    # are no_grad themselves.

    def choose_macro(self, d, game, rng):
        if self.explore_eps > 0 and rng.random() < self.explore_eps:
            omega = list(game.macros(d.state))
            return omega[int(rng.integers(len(omega)))]
        return d.macro

    def info(self, d, game) -> dict:
        micro = np.asarray(d.micro, dtype=np.float64)
        return {"decision": d, "micro": micro, **super().info(d, game)}


def mcts_like(cfg) -> MCTSAgent:
    """The mcts baseline for a training config's rl (``RLAgent.from_config``): under its
    self-play noise, with its search's halving of the noisy replays (mcts's own default
    halves) and the straight-in rule for ball in hand (as self-play places), so that the two
    differ in what rl learned and its budget, not in how the replays are spent or where the cue
    ball is put."""
    noise = cfg.selfplay.noise
    if not is_noisy(noise):
        return MCTSAgent()
    return MCTSAgent(noise=noise, robust_halving=cfg.search.robust_halving, placement=0)
