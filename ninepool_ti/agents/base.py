"""The agent interface and the shared ball-in-hand placement."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ninepool_ti.game.omega.geometry import Macro
from ninepool_ti.game.rules import TOL, ball_on, valid_placement
from ninepool_ti.game.state import GameState, free_spot_for_cue
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.table import Table

STRAIGHT_IN_BACKS = (0.35, 0.5, 0.25)  # m behind the ghost ball, in the order tried


@dataclass
class Choice:
    """A chosen shot: action (V0, phi, theta, a, b), the macro it came from, and notes."""

    action: np.ndarray  # [5]
    macro: Macro | None = None
    info: dict = field(default_factory=dict)


class Agent:
    """Base class: subclasses implement ``decide``; ``place`` has a sensible default.
    ``decide_steps`` is ``decide`` as a generator of the calls it makes (``search.Call``),
    for games played side by side (``ninepool_ti.game.play_runs``); an agent that does not
    search makes no calls there."""

    name = "agent"
    #: True for agents that take a ``noise`` option and plan for the execution noise the
    #: shots will meet (``make_agent`` passes it to them).
    plans_for_noise = False

    def decide(self, state: GameState, table: Table, rng: np.random.Generator) -> Choice:
        raise NotImplementedError

    def decide_steps(self, state: GameState, table: Table, rng: np.random.Generator):
        """``decide`` as a generator of ``search.Call`` (run it with ``search.run_steps``);
        here ``decide`` itself, with no calls to merge."""
        return self.decide(state, table, rng)
        yield  # a generator: never reached

    def place_steps(self, state: GameState, table: Table, rng: np.random.Generator):
        """``place`` as a generator of ``search.Call``, as ``decide_steps`` is ``decide``'s;
        here ``place`` itself, with no calls to merge."""
        return self.place(state, table, rng)
        yield  # a generator: never reached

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
                for back in STRAIGHT_IN_BACKS:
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


def place_many(balls, on_table, table: Table) -> tuple:
    """``Agent.place`` for S states after the break at once (numpy): the same straight-in
    rule, batched. balls [S, 10, 2], on_table [S, 10] (the cue ball's row is ignored).
    Returns (xy [S, 2], found [S]); where ``found`` is False no straight-in spot is free and
    xy is NaN (``Agent.place`` then falls back to ``free_spot_for_cue``).
    tests/agents/test_placement.py checks that both choose the same spot."""
    R = DEFAULT.ball.R
    balls = np.asarray(balls, dtype=np.float64)
    on = np.asarray(on_table, dtype=bool).copy()
    on[:, 0] = False
    s = np.arange(len(balls))
    tgt = ball_on(on)
    o = balls[s, np.maximum(tgt, 1)]  # [S, 2] the ball on
    v = table.pockets[None, :, :2] - o[:, None]  # [S, 6, 2]
    dist = np.sqrt((v * v).sum(-1))  # [S, 6]
    u = v / dist[..., None]
    back = 2 * R + np.array(STRAIGHT_IN_BACKS)
    xy = o[:, None, None] - back[None, None, :, None] * u[:, :, None]  # [S, 6, 3, 2]
    rel = balls[:, None, None] - xy[..., None, :]  # [S, 6, 3, 10, 2] balls seen from xy
    overlap = (np.sqrt((rel * rel).sum(-1)) < 2 * R - TOL) & on[:, None, None]
    # The cue ball's path xy -> o must pass every other object ball by 2R.
    seg = (o[:, None, None] - xy)[..., None, :]  # [S, 6, 3, 1, 2]
    t = np.clip((rel * seg).sum(-1) / (seg * seg).sum(-1), 0.0, 1.0)
    gap = xy[..., None, :] + t[..., None] * seg - balls[:, None, None]
    others = on & (np.arange(10) != tgt[:, None])
    blocked = (np.sqrt((gap * gap).sum(-1)) < 2 * R) & others[:, None, None]
    ok = table.on_cloth(xy, R) & ~overlap.any(-1) & ~blocked.any(-1)  # [S, 6, 3]
    ok &= (tgt > 0)[:, None, None]
    first = ok.argmax(-1)  # [S, 6] the first back that works, per pocket
    has = ok.any(-1)
    pocket = np.where(has, dist, np.inf).argmin(-1)  # the shortest object-ball path wins
    found = has.any(-1)
    out = xy[s, pocket, first[s, pocket]]
    out[~found] = np.nan
    return out, found


#: The spots a planner searches from with ball in hand (``placement_spots``): behind the ball
#: on, for each pocket, on the straight-in line and turned this many degrees about the ball
#: (cut shots), at these distances (m) behind the ghost ball.
PLACEMENT_ANGLES = (-25.0, 0.0, 25.0)
PLACEMENT_BACKS = (0.2, 0.45)


def placement_spots(state: GameState, table: Table) -> np.ndarray:
    """[P, 2] the legal ball-in-hand spots a planner considers (P at most 6 x 3 x 2): for each
    pocket, each angle of ``PLACEMENT_ANGLES`` and each distance of ``PLACEMENT_BACKS``,
    behind the ghost ball of the ball on for that pocket, turned about it; spots that
    overlap a ball or leave the playing area are left out."""
    R = DEFAULT.ball.R
    o = state.balls[state.ball_on]
    spots = []
    for p in table.pockets[:, :2]:
        u = (p - o) / np.linalg.norm(p - o)
        for angle in np.radians(PLACEMENT_ANGLES):
            c, s = np.cos(angle), np.sin(angle)
            w = np.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])
            for back in PLACEMENT_BACKS:
                xy = o - 2 * R * u - back * w
                if valid_placement(xy, state.balls, state.on_table, table, R)[0]:
                    spots.append(xy)
    return np.array(spots, dtype=np.float64).reshape(-1, 2)


def _clear(a, b, state, skip, R):
    d = b - a
    for k in range(1, 10):
        if k == skip or not state.on_table[k]:
            continue
        t = np.clip(np.dot(state.balls[k] - a, d) / np.dot(d, d), 0, 1)
        if np.linalg.norm(a + t * d - state.balls[k]) < 2 * R:
            return False
    return True
