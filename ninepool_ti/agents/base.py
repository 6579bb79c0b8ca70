"""The agent interface and the shared ball-in-hand placement."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ninepool_ti.game.omega.geometry import Macro
from ninepool_ti.game.rules import valid_placement
from ninepool_ti.game.state import GameState, free_spot_for_cue
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.table import Table


@dataclass
class Choice:
    """A chosen shot: action (V0, phi, theta, a, b), the macro it came from, and notes."""

    action: np.ndarray  # [5]
    macro: Macro | None = None
    info: dict = field(default_factory=dict)


class Agent:
    """Base class: subclasses implement ``decide``; ``place`` has a sensible default."""

    name = "agent"
    #: True for agents that take a ``noise`` option and plan for the execution noise the
    #: shots will meet (``make_agent`` passes it to them).
    plans_for_noise = False

    def decide(self, state: GameState, table: Table, rng: np.random.Generator) -> Choice:
        raise NotImplementedError

    def place(self, state: GameState, table: Table, rng: np.random.Generator) -> np.ndarray:
        """Ball in hand: a straight-in shot on the ball on, 0.35 m behind the ghost ball,
        for the pocket that gives the shortest object-ball path; the head spot otherwise."""
        R = DEFAULT.ball.R
        on = state.ball_on
        behind = state.is_break
        if on > 0 and not behind:
            o = state.balls[on]
            best, best_d = None, np.inf
            for p in table.pockets[:, :2]:
                u = (p - o) / np.linalg.norm(p - o)
                for back in (0.35, 0.5, 0.25):
                    xy = o - (2 * R + back) * u
                    ok, _ = valid_placement(xy, state.balls, state.on_table, table, R)
                    if ok and _clear(xy, o, state, on, R):
                        d = np.linalg.norm(p - o)
                        if d < best_d:
                            best, best_d = xy, d
                        break
            if best is not None:
                return best
        return free_spot_for_cue(state, table, rng, behind_head_string=behind)


def _clear(a, b, state, skip, R):
    d = b - a
    for k in range(1, 10):
        if k == skip or not state.on_table[k]:
            continue
        t = np.clip(np.dot(state.balls[k] - a, d) / np.dot(d, d), 0, 1)
        if np.linalg.norm(a + t * d - state.balls[k]) < 2 * R:
            return False
    return True
