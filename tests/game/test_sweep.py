"""Sweep macros (ninepool_ti.game.omega.sweep): pots found by simulation where Omega(s) has only
safeties, checked by playing them; and the run they rescue for the mcts player."""

import numpy as np
import pytest

from ninepool_ti import make_table, simulate_shots
from ninepool_ti.agents import get_agent
from ninepool_ti.game import rules
from ninepool_ti.game.omega import macros, natural_speed
from ninepool_ti.game.omega.sweep import sweep_macros
from ninepool_ti.game.runout import play_run, random_break

T = make_table("9ft")
SNOOKERED = 59  # held-out game 59 of seed 7: after the break no aiming path pots the 1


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
    # Each aim is the middle of its window: where the window is 3+ steps wide, the
    # directions one step either side pot too.
    from ninepool_ti.game.omega.sweep import STEP_DEG, SWEEP_PENALTY

    for m in found:
        width = round(2 * SWEEP_PENALTY / m.difficulty / np.radians(STEP_DEG))
        if width >= 3:
            side = np.array([(m.speed, m.phi + d, 0, 0, 0) for d in (-STEP_DEG, STEP_DEG)])
            assert all(_pots(snooker, side)), (m.phi, width)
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
    from ninepool_ti.game.omega.sweep import sweep_size

    for agent in (get_agent("mcts"), get_agent("greedy", sweep=True)):
        dec = agent.decide(snooker, T, np.random.default_rng(0))
        assert dec.macro.kind == "sweep"
        assert dec.info["n_simulated"] > sweep_size() == 1440 * 4


def test_a_sweep_aims_at_the_middle_of_a_wide_window():
    # A straight-in shot into a corner: the widest potting window is centred on the line.
    pocket = T.pockets[5, :2]
    d = (np.array([T.w / 2, T.l / 2]) - pocket) / np.linalg.norm([T.w / 2, T.l / 2] - pocket)
    balls = np.zeros((10, 2))
    on = np.zeros(10, bool)
    balls[1], balls[0] = pocket + 0.35 * d, pocket + 1.0 * d
    on[[0, 1]] = True
    best = sweep_macros(balls, on, T)[0]
    from ninepool_ti.game.omega.sweep import STEP_DEG, SWEEP_PENALTY

    width = round(2 * SWEEP_PENALTY / best.difficulty / np.radians(STEP_DEG))
    assert width >= 3
    line = np.degrees(np.arctan2(-d[1], -d[0])) % 360  # the straight-in aim lies in the window
    assert abs((best.phi - line + 180) % 360 - 180) <= width * STEP_DEG / 2
    state = type("S", (), {"balls": balls, "on_table": on})
    side = np.array([(best.speed, best.phi + s * STEP_DEG, 0, 0, 0) for s in (-1, 1)])
    assert all(_pots(state, side))


def test_with_sweeps_counts_only_shots_it_simulated(snooker):
    from ninepool_ti.game.omega.sweep import sweep_size, with_sweeps

    om = macros(snooker.balls, snooker.on_table, T)
    found, n = with_sweeps(om, snooker.balls, snooker.on_table, T)
    assert n == sweep_size() and len(found) > len(om)
    empty = snooker.on_table.copy()
    empty[1:] = False  # no ball to shoot at: no macro, nothing simulated
    assert with_sweeps([], snooker.balls, empty, T) == ([], 0)
