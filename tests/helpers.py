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
