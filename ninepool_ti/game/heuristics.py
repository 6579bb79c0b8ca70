"""The pure-search player's evaluator, used by the agents and by ``learn`` as a prior.

Q(s, A) = 2 P(pot) - 1, where P(pot) = erf(tol / (sigma sqrt 2)) is the chance that an aim
error of spread ``sigma`` stays within the macro's angular tolerance tol = 1 / difficulty; the
policy is the physics default micro (no aim correction, the macro's natural speed, no
elevation, centre ball).
"""

from __future__ import annotations

from math import erf, sqrt

import numpy as np

from ninepool_ti.game.omega.macro import difficulties, natural_speed
from ninepool_ti.game.search_game import MICRO_HIGH, MICRO_LOW


def heuristic_q(macros, sigma_deg: float) -> np.ndarray:
    """[M] Q of macros: 2 erf(tol / (sigma sqrt 2)) - 1 with tol = 1 / difficulty (rad) and
    sigma the aim spread in degrees. Reads only the difficulties: a lazy ``MacroSet`` is never
    built."""
    s = np.radians(sigma_deg) * sqrt(2.0)
    d = difficulties(macros).tolist()
    return np.array([2.0 * erf(1.0 / max(x, 1e-9) / s) - 1.0 for x in d], dtype=np.float64)


def default_micros(macros, dtype=np.float64) -> np.ndarray:
    """[M, 5] the physics default micro (dpsi, V0, theta, a, b) of each macro: (0, the
    macro's natural speed within the micro box, 0, 0, 0)."""
    out = np.zeros((len(macros), 5), dtype)
    for i, m in enumerate(macros):
        out[i, 1] = natural_speed(m)
    out[:, 1] = np.clip(out[:, 1], MICRO_LOW[1], MICRO_HIGH[1])
    return out


class HeuristicEvaluator:
    """Q from shot difficulty, pi the default micro (implements ``search.Evaluator``)."""

    def __init__(self, sigma_deg: float = 0.15):
        self.sigma_deg = sigma_deg

    def q(self, states, macros_per_state):
        return [heuristic_q(ms, self.sigma_deg) for ms in macros_per_state]

    def policy(self, state, macros):
        return default_micros(macros)
