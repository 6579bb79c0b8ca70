"""The floor: a random macro from Omega(s) at its natural speed with random spin."""

from __future__ import annotations

import numpy as np

from ninepool_ti.agents.base import Agent, Choice
from ninepool_ti.agents.registry import register
from ninepool_ti.game.omega import macros, natural_speed


@register("random")
class RandomAgent(Agent):
    def decide(self, state, table, rng):
        om = macros(state.balls, state.on_table, table)
        m = om[int(rng.integers(len(om)))]
        a = np.array(
            [
                natural_speed(m) * rng.uniform(0.8, 1.5),
                m.phi,
                0.0,
                rng.uniform(-0.3, 0.3),
                rng.uniform(-0.4, 0.4),
            ]
        )
        return Choice(a, m, {"n_macros": len(om)})
