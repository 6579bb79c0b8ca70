"""The trained player ``rl``: the planner with the learned Q and pi (``NetEvaluator``).

Registered with ``ninepool_ti``'s agent registry through the ``ninepool.agents`` entry point.
"""

from __future__ import annotations

import os

import numpy as np
import torch

from learn.config import from_dict
from learn.learner import read_checkpoint
from learn.net_evaluator import NetEvaluator
from learn.nets import build_net
from ninepool_ti import ConfigError
from ninepool_ti.agents import PlannerAgent
from search import SearchConfig


def load_player(checkpoint: str, device: str = "cpu"):
    """(net, TrainConfig) from a training checkpoint (``runs/NAME/ckpt.pt``)."""
    if not os.path.exists(checkpoint):
        raise ConfigError(f"no such checkpoint: {checkpoint}")
    try:
        ck = read_checkpoint(checkpoint, map_location=device)
    except Exception as e:  # a truncated or foreign file
        raise ConfigError(f"cannot read checkpoint {checkpoint}: {e}") from None
    cfg = from_dict(ck["extra"]["config"], checkpoint)
    net = build_net(ck["net_config"])
    net.load_state_dict(ck["learner"]["net"])
    net.to(device).eval()
    return net, cfg


class RLAgent(PlannerAgent):
    """``checkpoint``: a training checkpoint; or pass ``net`` and ``search`` directly."""

    name = "rl"

    def __init__(
        self,
        checkpoint: str | None = None,
        net=None,
        search: SearchConfig | None = None,
        noise=None,
        max_macros: int = 8,
        device: str = "cpu",
        sweep: bool = False,
    ):
        if net is None:
            if checkpoint is None:
                raise ConfigError("the rl agent needs --checkpoint runs/NAME/ckpt.pt")
            net, cfg = load_player(checkpoint, device)
            search = search or cfg.search
            max_macros = cfg.selfplay.max_macros
            sweep = cfg.selfplay.sweep
        super().__init__(search or SearchConfig(batch_size=16), noise, max_macros, sweep)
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
        )

    def evaluator_for(self, table):
        if self._ev is None or self._ev.table is not table:
            self._ev = NetEvaluator(self.net, table, self.device)
        return self._ev

    def plan(self, state, table, rng):
        with torch.no_grad():
            return super().plan(state, table, rng)

    def choose_macro(self, d, game, rng):
        if self.explore_eps > 0 and rng.random() < self.explore_eps:
            omega = list(game.macros(d.state))
            return omega[int(rng.integers(len(omega)))]
        return d.macro

    def info(self, d, game) -> dict:
        micro = np.asarray(d.micro, dtype=np.float64)
        return {"decision": d, "micro": micro, **super().info(d, game)}
