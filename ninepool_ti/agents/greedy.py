"""A one-ply greedy player on the parallel shot API.

It takes the easiest few macros of Omega(s), simulates a grid of micro variants of each (speed
and spin) in ONE batched call, and scores every outcome by whether it is a legal pot (a legal
9 best) and how easy the next shot is (the best difficulty of Omega(s')). Under execution
noise it re-simulates the best candidates under several noise draws and ranks by the mean
(``robust``), since the max over noiseless outcomes is optimistic.
"""

from __future__ import annotations

import numpy as np

from ninepool_ti.agents.base import Agent, Choice
from ninepool_ti.agents.registry import register
from ninepool_ti.errors import ConfigError
from ninepool_ti.game import rules
from ninepool_ti.game.omega import difficulties, macros, macros_batch, natural_speed, with_sweeps
from ninepool_ti.physics.noise import noise_or_none
from ninepool_ti.physics.shots import simulate_shots

SPEED_FACTORS = (0.8, 1.0, 1.3, 1.7, 2.2)
DRAWS = (-0.45, -0.2, 0.0, 0.2, 0.45)
SIDES = (-0.2, 0.0, 0.2)
NEXT_SCALE = 400.0  # difficulty at which the next shot's ease is worth e^-1


def score_outcomes(res, on_before, table):
    """[K] value of K simulated outcomes: 2 for a legal 9, 1 + ease of the next shot for
    another legal pot, 0 otherwise (miss or foul; ``rules.rewards_batch``)."""
    k = len(res)
    rewards, continues = rules.rewards_batch(res, np.repeat(on_before[None], k, 0))
    score = np.where(rewards == 1.0, 2.0, 0.0)
    cont = np.nonzero(continues)[0]
    if len(cont):
        om = macros_batch(
            res.final_xy[cont],
            res.on_table[cont],
            table,
            kinds=("direct", "bank", "combo"),
            lazy=True,  # only the easiest difficulty is read
        )
        for i, o in zip(cont, om):
            d = float(difficulties(o).min()) if len(o) else 1e6
            score[i] = 1.0 + np.exp(-d / NEXT_SCALE)
    return score


@register("greedy")
class GreedyAgent(Agent):
    plans_for_noise = True

    def __init__(
        self, n_macros: int = 4, noise=None, robust: int = 8, top: int = 6, sweep: bool = False
    ):
        for key, count, least in (
            ("n_macros", n_macros, 1),
            ("top", top, 1),
            ("robust", robust, 0),
        ):
            if count < least:
                raise ConfigError(f"agent 'greedy' option {key!r} must be >= {least}, not {count}")
        self.n_macros = n_macros
        self.sweep = sweep  # off: the baseline as published; on: mcts's snooker escapes too
        self.noise = noise_or_none(noise)
        self.robust = robust
        self.top = top

    def candidates(self, state, table):
        """(macros, actions [K, 5], owning macro [K], shots a sweep simulated)."""
        om = macros(state.balls, state.on_table, table)[: self.n_macros]
        swept = 0
        if self.sweep:
            om, swept = with_sweeps(om, state.balls, state.on_table, table)
            om = om[: self.n_macros]
        acts, owner = [], []
        for j, m in enumerate(om):
            v = natural_speed(m)
            for f in SPEED_FACTORS:
                for b in DRAWS:
                    for a in SIDES:
                        acts.append((min(v * f, 7.0), m.phi, 0.0, a, b))
                        owner.append(j)
        return om, np.array(acts), np.array(owner), swept

    def decide(self, state, table, rng):
        om, acts, owner, swept = self.candidates(state, table)
        k = len(acts)
        bb = np.repeat(state.balls[None], k, 0)
        oo = np.repeat(state.on_table[None], k, 0)
        res = simulate_shots(bb, oo, acts, table=table, validate_input=False)
        score = score_outcomes(res, state.on_table, table)
        n_sim = k + swept
        best = int(np.argmax(score))
        if self.noise is not None and self.robust > 1 and score.max() > 0:
            # Rank the best few by their mean under the noise the shot will meet.
            top = np.argsort(-score)[: self.top]
            rep = np.repeat(top, self.robust)
            seed = int(rng.integers(2**31))
            noisy = self.noise.apply(acts[rep], seed=seed, shot_index=np.arange(len(rep)))
            n = len(rep)  # top x robust: may be more than the candidates
            rb = np.repeat(state.balls[None], n, 0)
            ro = np.repeat(state.on_table[None], n, 0)
            r2 = simulate_shots(rb, ro, noisy, table=table, validate_input=False)
            s2 = score_outcomes(r2, state.on_table, table)
            mean = s2.reshape(len(top), self.robust).mean(1)
            best = int(top[np.argmax(mean)])
            n_sim += len(rep)
        return Choice(
            acts[best],
            om[owner[best]],
            {"n_simulated": n_sim, "value": float(score[best]), "n_macros": len(om)},
        )
