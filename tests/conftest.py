import numpy as np
import pytest
from helpers import simulate_one

from ninepool_ti.game import rack_nine, random_actions, random_layouts


@pytest.fixture
def sim_one():
    return simulate_one


@pytest.fixture(scope="session")
def random_batch():
    """2048 random layouts and shots (the benchmark's distribution)."""
    rng = np.random.default_rng(1234)
    n = 2048
    balls = random_layouts(n, rng)
    on = np.ones((n, 10), bool)
    act = random_actions(n, rng)
    return balls, on, act


@pytest.fixture(scope="session")
def breaks_batch():
    """512 full-rack breaks from random spots behind the head string."""
    rng = np.random.default_rng(99)
    n = 512
    balls = np.stack([rack_nine(rng) for _ in range(n)])
    balls[:, 0, 0] = rng.uniform(0.2, 1.07, n)
    balls[:, 0, 1] = rng.uniform(0.2, 0.6, n)
    on = np.ones((n, 10), bool)
    aim = np.degrees(np.arctan2(balls[:, 1, 1] - balls[:, 0, 1], balls[:, 1, 0] - balls[:, 0, 0]))
    act = np.stack(
        [
            rng.uniform(5, 8, n),
            aim + rng.normal(0, 0.3, n),
            np.zeros(n),
            np.zeros(n),
            rng.uniform(-0.2, 0.2, n),
        ],
        1,
    )
    return balls, on, act
