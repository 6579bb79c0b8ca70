"""The trained player ``rl``: the planner with the learned Q and pi (``NetEvaluator``)."""

from __future__ import annotations

import numpy as np
import torch

from ninepool_ti.adapter import NineBall, micros_to_actions
from ninepool_ti.agents import register
from ninepool_ti.agents.base import Agent, Decision
from ninepool_ti.errors import ConfigError
from search import SearchConfig, plan

from .evaluator import NetEvaluator


def load_player(checkpoint: str, device: str = "cpu"):
    """(net, TrainConfig) from a training checkpoint (``runs/NAME/ckpt.pt``)."""
    import os

    from .config import from_dict
    from .learner import read_checkpoint
    from .nets import build_net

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


@register("rl")
class RLAgent(Agent):
    """``checkpoint``: a training checkpoint; or pass ``net`` and ``search`` directly."""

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
        self.net = net
        self.search = search or SearchConfig(batch_size=16)
        self.noise = None if noise in (None, "none") else noise
        self.max_macros = max_macros
        self.sweep = sweep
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

    def evaluator(self, table):
        if self._ev is None or self._ev.table is not table:
            self._ev = NetEvaluator(self.net, table, self.device)
        return self._ev

    def plan(self, state, table, rng):
        seed = int(rng.integers(2**31))
        game = NineBall(
            table, noise=self.noise, max_macros=self.max_macros, seed=seed, sweep=self.sweep
        )
        root = game.root(state.balls, state.on_table)
        with torch.no_grad():
            d = plan(game, self.evaluator(table), root, self.search, rng=seed)
        return d, game

    def decide(self, state, table, rng):
        d, game = self.plan(state, table, rng)
        macro, micro = d.macro, np.asarray(d.micro, dtype=np.float64)
        if self.explore_eps > 0 and rng.random() < self.explore_eps:
            omega = list(game.macros(d.state))
            macro = omega[int(rng.integers(len(omega)))]
        action = micros_to_actions(macro, micro[None])[0]
        info = {
            "decision": d,
            "micro": micro,
            "trials": d.num_trials,
            "n_simulated": game.shots_simulated,
            "value": d.value,
        }
        return Decision(action, macro, info)
