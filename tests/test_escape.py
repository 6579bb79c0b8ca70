"""Sweep macros (ninepool_ti.escape): pots found by simulation where Omega(s) has only
safeties, checked by playing them; and the run they rescue for the mcts player."""

import numpy as np
import pytest

from ninepool_ti import make_table, rules, simulate_shots
from ninepool_ti.agents import get_agent
from ninepool_ti.aiming import macros, natural_speed
from ninepool_ti.escape import sweep_macros
from ninepool_ti.evaluate import play_run, random_break

T = make_table("9ft")
SNOOKERED = 1  # held-out game 1 of seed 7: after the break no aiming path pots the 1


@pytest.fixture(scope="module")
def snooker():
    state, _ = random_break(np.random.default_rng([7, SNOOKERED]), T, False)
    om = macros(state.balls, state.on_table, T)
    assert om and all(m.kind == "safe" for m in om), "the fixture must be a snooker"
    assert not state.ball_in_hand
    return state


def _pots(state, acts):
    k = len(acts)
    on = np.repeat(state.on_table[None], k, 0)
    res = simulate_shots(np.repeat(state.balls[None], k, 0), on, acts, table=T)
    return [rules.reward(v) >= 0 for v in rules.judge_batch(res, on)]  # legal pots


def test_every_sweep_macro_pots_when_played_as_found(snooker):
    found = sweep_macros(snooker.balls, snooker.on_table, T)
    assert 1 <= len(found) <= 4
    acts = np.array([(m.speed, m.phi, 0.0, 0.0, 0.0) for m in found])
    assert all(_pots(snooker, acts))
    assert all(m.kind == "sweep" and m.target == 1 and natural_speed(m) == m.speed for m in found)
    # Widest window first, and distinct directions.
    diffs = [m.difficulty for m in found]
    assert diffs == sorted(diffs)
    phis = [m.phi for m in found]
    for i in range(len(phis)):
        for j in range(i):
            assert abs((phis[i] - phis[j] + 180) % 360 - 180) >= 1.0


def test_a_sweep_that_pots_nothing_returns_no_macro(snooker):
    # At 0.3 m/s the cue ball stops long before any pot is possible.
    assert sweep_macros(snooker.balls, snooker.on_table, T, speeds=(0.3,)) == []


def test_mcts_runs_out_of_the_snooker_only_with_sweep_macros():
    with_sweep = play_run(get_agent("mcts"), SNOOKERED, 7, None, T)
    without = play_run(get_agent("mcts", sweep=False), SNOOKERED, 7, None, T)
    assert without.pocketed == 0 and not without.run_out
    assert with_sweep.pocketed >= 1


def test_the_sweep_counts_in_the_shots_a_decision_simulated(snooker):
    from ninepool_ti.escape import sweep_size

    for agent in (get_agent("mcts"), get_agent("greedy", sweep=True)):
        dec = agent.decide(snooker, T, np.random.default_rng(0))
        assert dec.macro.kind == "sweep"
        assert dec.info["n_simulated"] > sweep_size() == 1440 * 4
