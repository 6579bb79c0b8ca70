"""greedy's noisy ranking of its best candidates."""

import numpy as np

from ninepool_ti import make_agent, make_table, random_break


def test_more_noisy_replays_than_candidates_are_simulated_whole():
    """top x robust replays can outnumber the candidates of the position (75 a macro): every
    replay is simulated from the position, and the choice is one of the candidates."""
    table = make_table("9ft")
    state, _ = random_break(np.random.default_rng(0), table)
    agent = make_agent("greedy:robust=64,top=4,n_macros=1", noise="fastfiz")
    om, acts, _, swept = agent.candidates(state, table)
    assert len(acts) < 4 * 64
    choice = agent.decide(state, table, np.random.default_rng(1))
    assert choice.info["n_simulated"] == len(acts) + swept + 4 * 64
    assert any(np.array_equal(choice.action, a) for a in acts)
