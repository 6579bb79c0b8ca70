"""Ball in hand: ``place_many`` (batched, used by the Gymnasium env) is ``Agent.place``."""

import numpy as np

from ninepool_ti.agents.base import Agent, place_many
from ninepool_ti.game import GameState, random_layouts
from ninepool_ti.physics import make_table


def test_place_many_chooses_what_agent_place_chooses():
    table = make_table("9ft")
    rng = np.random.default_rng(3)
    n = 300
    balls = random_layouts(n, rng, table)
    on = rng.random((n, 10)) < 0.6
    on[:, 0] = False
    on[np.arange(n), rng.integers(1, 10, n)] = True  # a ball on in every state
    # Some states with the ball on (the 1) ringed by six balls: every straight-in path is
    # blocked and Agent.place falls back to a free spot.
    R = 0.028575
    ring = np.arange(0, n, 10)
    ang = np.radians(np.arange(6) * 60.0 + 15.0)
    balls[ring, 1] = (0.6, 1.2)
    balls[ring, 2:8] = np.array([0.6, 1.2]) + (2 * R + 1e-4) * np.stack(
        [np.cos(ang), np.sin(ang)], 1
    )
    on[ring] = False
    on[ring, 1:8] = True
    xy, found = place_many(balls, on, table)
    agent = Agent()
    n_found = 0
    for k in range(n):
        state = GameState(balls[k], on[k], is_break=False, ball_in_hand=True)
        want = agent.place(state, table, None)
        if found[k]:
            n_found += 1
            np.testing.assert_allclose(xy[k], want, rtol=0, atol=1e-12, err_msg=f"state {k}")
        else:
            assert np.isnan(xy[k]).all()
            assert k in ring  # only the ringed states have no straight-in spot
            np.testing.assert_array_equal(want, table.head_spot)  # the fallback: head spot
    assert n_found == n - len(ring)
