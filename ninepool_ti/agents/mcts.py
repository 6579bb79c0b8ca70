"""The paper's comparison player, "pure MCTS": basic physics and search, no learned Q or pi.

The same planner as the learned agent (``search.plan``) with a heuristic evaluator:
Q(s, A) = 2 P(pot) - 1, where P(pot) = erf(tol / (sigma sqrt 2)) is the chance that an aim
error of spread ``sigma`` stays within the macro's angular tolerance tol = 1 / difficulty; the
policy is the physics default micro (no adjustment, natural speed, centre ball).
"""

from __future__ import annotations

from math import erf, sqrt

import numpy as np

from search import SearchConfig, plan

from ..adapter import NineBall
from ..aiming import difficulties, natural_speed
from . import register
from .base import Agent, Decision


def heuristic_q(macros, sigma_deg: float) -> np.ndarray:
    """[M] Q of macros: 2 erf(tol / (sigma sqrt 2)) - 1 with tol = 1 / difficulty (rad) and
    sigma the aim spread in degrees (also the learned net's residual prior, learn.nets).
    Reads only the difficulties: a lazy ``MacroSet`` is never built."""
    s = np.radians(sigma_deg) * sqrt(2.0)
    d = difficulties(macros).tolist()
    return np.array([2.0 * erf(1.0 / max(x, 1e-9) / s) - 1.0 for x in d], dtype=np.float64)


class HeuristicEvaluator:
    """Q from shot difficulty, pi from physics (implements ``search.Evaluator``)."""

    def __init__(self, sigma_deg: float = 0.15):
        self.sigma_deg = sigma_deg

    def q(self, states, macros_per_state):
        return [heuristic_q(ms, self.sigma_deg) for ms in macros_per_state]

    def policy(self, state, macros):
        return np.array([[0.0, natural_speed(m), 0.0, 0.0, 0.0] for m in macros])


@register("mcts")
class MCTSAgent(Agent):
    def __init__(
        self,
        noise=None,
        batch_size: int = 64,
        max_steps: int = 200,
        robust: int = 0,
        robust_candidates: int = 8,
        noisy_trials: bool = False,
        sigma_deg: float | None = None,
        max_macros: int = 8,
        seed: int = 0,
        sweep: bool = True,
    ):
        noisy = noise not in (None, "none")
        self.game_noise = noise if noisy else None
        self.noisy_trials = noisy_trials
        # Under execution noise the search ranks its best candidates by replays under noise.
        self.config = SearchConfig(
            batch_size=batch_size,
            max_steps=max_steps,
            robust=robust or (32 if noisy else 0),
            robust_candidates=robust_candidates,
            robust_across_macros=noisy,
            # A sweep macro's policy is an exact shot found by simulation: try it as is.
            mean_first=sweep,
        )
        sigma = sigma_deg if sigma_deg is not None else (0.3 if noisy else 0.1)
        self.evaluator = HeuristicEvaluator(sigma)
        self.max_macros = max_macros
        self.sweep = sweep

    def decide(self, state, table, rng):
        seed = int(rng.integers(2**31))
        game = NineBall(
            table,
            noise=self.game_noise,
            max_macros=self.max_macros,
            noisy_trials=self.noisy_trials,
            seed=seed,
            sweep=self.sweep,
        )
        root = game.root(state.balls, state.on_table)
        d = plan(game, self.evaluator, root, self.config, rng=seed)
        from ..adapter import micros_to_actions

        action = micros_to_actions(d.macro, d.micro[None])[0]
        return Decision(
            action,
            d.macro,
            {"n_simulated": game.shots_simulated, "trials": d.num_trials, "value": d.value},
        )
