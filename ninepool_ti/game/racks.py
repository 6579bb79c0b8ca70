"""Random and standard ball layouts (numpy), used by the benchmark, tests and the game."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.table import Table, make_table


def random_layouts(n: int, rng: np.random.Generator, table: Table | None = None, R=None, k=10):
    """[n, 10, 2] centres of ``k`` balls spread uniformly over the cloth without overlap.

    Balls keep one radius of clearance from the cushions and a small gap from each other.
    """
    table = table or make_table("9ft")
    R = R or DEFAULT.ball.R
    out = np.zeros((n, 10, 2))
    lo = np.array([2 * R, 2 * R])
    hi = np.array([table.w - 2 * R, table.l - 2 * R])
    for s in range(n):
        placed = []
        while len(placed) < k:
            p = lo + rng.random(2) * (hi - lo)
            if all(np.hypot(*(p - q)) > 2 * R + 1e-3 for q in placed):
                placed.append(p)
        out[s, :k] = placed
    return out


def rack_nine(
    rng: np.random.Generator | None = None,
    table: Table | None = None,
    R=None,
    gap: float = 2e-6,
    shuffle: bool = True,
):
    """A nine-ball diamond rack: [10, 2] centres (row 0 unused for the cue ball, set to the
    head spot). The 1 sits on the foot spot at the apex, the 9 in the centre, the others at
    random (WPA rule 3.2). Neighbours are separated by ``gap`` metres (a frozen rack)."""
    table = table or make_table("9ft")
    R = R or DEFAULT.ball.R
    spots = rack_spots(table, R, gap)
    others = list(OTHERS)
    if shuffle:
        rng = rng or np.random.default_rng()
        others = list(rng.permutation(others))
    out = np.zeros((10, 2))
    out[0] = table.head_spot
    out[[1, 9]] = spots[[0, 4]]
    out[others] = spots[OTHER_SPOTS]
    return out


#: The balls ``rack_nine`` shuffles (all but the 1 at the apex and the 9 in the centre), and the
#: diamond's spots they take, in order (spot 0 is the apex, spot 4 the centre).
OTHERS = (2, 3, 4, 5, 6, 7, 8)
OTHER_SPOTS = [1, 2, 3, 5, 6, 7, 8]


def rack_spots(table: Table, R: float, gap: float = 2e-6) -> np.ndarray:
    """[9, 2] the diamond's spots of a frozen rack on ``table`` (read-only)."""
    return _diamond(float(table.foot_spot[0]), float(table.foot_spot[1]), 2 * R + gap)


@lru_cache(maxsize=16)
def _diamond(x: float, y: float, d: float) -> np.ndarray:
    """[9, 2] the diamond's spots, apex at (x, y), rows of 1, 2, 3, 2, 1 balls d apart,
    going away from the breaker (read-only; cached, racks are drawn for every game)."""
    spots = []
    for r, cnt in enumerate([1, 2, 3, 2, 1]):
        yr = y + r * d * np.sqrt(3) / 2
        for c in range(cnt):
            spots.append((x + (c - (cnt - 1) / 2) * d, yr))
    out = np.array(spots)
    out.flags.writeable = False
    return out


def random_actions(n: int, rng: np.random.Generator) -> np.ndarray:
    """[n, 5] the benchmark's random shots: phi uniform, V0 in [0.5, 6] m/s, theta 0, a and b
    uniform in +-0.25."""
    return np.stack(
        [
            rng.uniform(0.5, 6, n),
            rng.uniform(0, 360, n),
            np.zeros(n),
            rng.uniform(-0.25, 0.25, n),
            rng.uniform(-0.25, 0.25, n),
        ],
        1,
    )
