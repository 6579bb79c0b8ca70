"""Helpers shared by the tests (an ordinary module: ``from helpers import simulate_one``)."""

import numpy as np

from ninepool_ti import BALL_IDS, simulate_shots
from ninepool_ti.physics import DEFAULT

R = DEFAULT.ball.R


def shot_arrays(balls: dict, action, n=1):
    """Arrays for simulate_shots from {"cue": (x, y), "1": ...} and (V0, phi, theta, a, b)."""
    b = np.zeros((n, 10, 2))
    on = np.zeros((n, 10), bool)
    for k, xy in balls.items():
        i = BALL_IDS.index(k)
        b[:, i] = xy
        on[:, i] = True
    a = np.tile(np.asarray(action, dtype=np.float64), (n, 1))
    return b, on, a


def simulate_one(balls: dict, action, **kw):
    b, on, a = shot_arrays(balls, action)
    return simulate_shots(b, on, a, **kw)


def two_shot_game(table):
    """[break, shot] ShotRecords (traced) of a tiny game: a break from (0.635, 0.5) at the
    1 ball, then the easiest macro's shot at the ball on, at its natural speed."""
    from ninepool_ti.game.omega import macros, natural_speed
    from ninepool_ti.game.state import new_game, place_cue_ball, play_shot

    g = new_game(np.random.default_rng(0), table)
    g = place_cue_ball(g, [0.635, 0.5], table)
    aim = np.degrees(np.arctan2(*(g.balls[1] - g.balls[0])[::-1]))
    g, brk = play_shot(g, [6.0, aim, 0.0, 0.0, 0.0], table=table, trace=True)
    m = macros(g.balls, g.on_table, table)[0]
    g, shot = play_shot(g, [natural_speed(m), m.phi, 0, 0, 0], table=table, trace=True)
    shot.macro = m
    return [brk, shot]


def random_micros(k, seed):
    """[k, 5] micros (dpsi, V0, theta, a, b) drawn around the default shot: aim within a
    fraction of a degree, any speed of 1-5 m/s, elevation up to 10 degrees, small spin."""
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [
            rng.normal(0, 0.3, k),
            rng.uniform(1.0, 5.0, k),
            rng.uniform(0, 10, k),
            rng.normal(0, 0.2, k),
            rng.normal(0, 0.2, k),
        ]
    )
