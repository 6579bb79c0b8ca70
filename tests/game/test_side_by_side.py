"""Games side by side (``play_runs``, ``NineBall.simulate_merged``): the same games as one by
one, in fewer and larger launches."""

import numpy as np
import pytest
from helpers import random_micros

from ninepool_ti import make_table
from ninepool_ti.agents import make_agent
from ninepool_ti.game import evaluate, play_run, play_runs
from ninepool_ti.game.omega.macro import difficulties
from ninepool_ti.game.runout import random_break
from ninepool_ti.game.search_game import NineBall

T = make_table("9ft")


def _roots(n):
    out, g = [], 0
    while len(out) < n:
        s, _ = random_break(np.random.default_rng([8, g]), T)
        g += 1
        if s.on_table[0] and s.ball_on > 0:
            game = NineBall(T, noise="fastfiz", seed=g, noisy_trials=True)
            root = game.root(s.balls, s.on_table)
            if len(game.macros(root)) >= 2:
                out.append((game, root))
    return out


def _calls(pairs):
    calls = []
    for i, (game, root) in enumerate(pairs):
        ms = list(game.macros(root))
        rows = [ms[j % len(ms)] for j in range(5)]
        calls += [
            (game, "simulate", (root, ms[0], random_micros(3, i))),
            (game, "simulate_batch", (root, rows, random_micros(5, 10 + i))),
            (game, "simulate_noisy_batch", (root, rows, random_micros(5, 20 + i), 77 + i)),
            (game, "simulate_noisy", (root, ms[-1], random_micros(4, 30 + i), 5)),
        ]
    return calls


def test_merged_simulations_are_each_calls_own_outcomes():
    merged_games, alone_games = _roots(3), _roots(3)
    merged = merged_games[0][0].simulate_merged(_calls(merged_games))
    alone = [getattr(g, m)(*a) for g, m, a in _calls(alone_games)]
    assert len(merged) == len(alone) == 12
    for (sa, ra, ta), (sb, rb, tb) in zip(merged, alone):
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(ta, tb)
        for x, y in zip(sa, sb):
            np.testing.assert_array_equal(x.balls, y.balls)
            np.testing.assert_array_equal(x.on_table, y.on_table)
            if x.omega is not None or y.omega is not None:
                np.testing.assert_array_equal(difficulties(x.omega), difficulties(y.omega))
                assert [m.name for m in x.omega] == [m.name for m in y.omega]
    # The games' counters move as their own calls would move them (noisy trials included).
    for (a, _), (b, _) in zip(merged_games, alone_games):
        assert (a.shots_simulated, a._calls) == (b.shots_simulated, b._calls)
    # Games on one table with one Omega(s) size may share a launch.
    assert merged_games[0][0].merge_key == merged_games[1][0].merge_key
    assert NineBall(T, max_macros=4).merge_key != merged_games[0][0].merge_key


def _shots(agent, games, side_by_side):
    seen = {}
    if side_by_side:
        results = play_runs(
            agent,
            games,
            4,
            "fastfiz",
            T,
            side_by_side=side_by_side,
            on_shot=lambda g, s, d, r: seen.setdefault(g, []).append(d.action.copy()),
        )
    else:
        results = []
        for g in games:
            on_shot = lambda s, d, r, g=g: seen.setdefault(g, []).append(d.action.copy())  # noqa: E731
            results.append(play_run(agent, g, 4, "fastfiz", T, on_shot=on_shot))
    return results, seen


@pytest.mark.parametrize("spec", ["mcts:max_steps=40", "greedy"])
def test_games_side_by_side_are_the_games_one_by_one(spec):
    agent = make_agent(spec, noise="fastfiz")
    games = list(range(7))
    alone, shots_alone = _shots(agent, games, 0)
    together, shots_together = _shots(agent, games, 3)
    assert [r.game for r in together] == games
    for a, b in zip(alone, together):
        assert (a.run_out, a.pocketed, a.shots) == (b.run_out, b.pocketed, b.shots)
        assert a.truncated == b.truncated
        assert len(a.decision_s) == len(b.decision_s)
    assert shots_alone.keys() == shots_together.keys()
    for g in shots_alone:
        np.testing.assert_array_equal(np.array(shots_alone[g]), np.array(shots_together[g]))
    assert sum(r.shots for r in alone) > len(games)  # some games went on after a pot


def test_evaluate_side_by_side_reports_the_same_games():
    agent = make_agent("mcts:max_steps=40", noise="fastfiz")
    a = evaluate(agent, games=5, seed=6, noise="fastfiz", progress=False)
    b = evaluate(agent, games=5, seed=6, noise="fastfiz", progress=False, side_by_side=4)
    for key in ("run_out_rate", "consecutive_hist", "shots", "truncated_shots", "run_out_ci95"):
        assert a[key] == b[key], key
    assert b["mean_decision_s"] > 0
