"""Ball in hand: ``place_many`` (batched, used by the Gymnasium env) is ``Agent.place``; a
planner under noise searches from several spots (``PlannerAgent.place_steps``)."""

import numpy as np
import pytest

from ninepool_ti.agents import NOISY_PLACEMENT, make_agent
from ninepool_ti.agents.base import (
    PLACEMENT_ANGLES,
    PLACEMENT_BACKS,
    Agent,
    place_many,
    placement_spots,
)
from ninepool_ti.errors import ConfigError
from ninepool_ti.game import GameState, random_layouts
from ninepool_ti.game.rules import valid_placement
from ninepool_ti.game.runout import play_run, play_runs, random_break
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


# --- a planner's ball in hand: searched from several spots ------------------------------

T = make_table("9ft")


def _ball_in_hand_games(seed, n):
    return [
        g for g in range(40) if random_break(np.random.default_rng([seed, g]), T)[0].ball_in_hand
    ][:n]


def _ball_in_hand_state(seed=3018):
    g = _ball_in_hand_games(seed, 1)[0]
    return random_break(np.random.default_rng([seed, g]), T)[0]


def test_placement_spots_are_legal_and_lie_behind_the_ball_on():
    state = _ball_in_hand_state()
    spots = placement_spots(state, T)
    assert 2 <= len(spots) <= 6 * len(PLACEMENT_ANGLES) * len(PLACEMENT_BACKS)
    R = 0.028575
    o = state.balls[state.ball_on]
    for xy in spots:
        assert valid_placement(xy, state.balls, state.on_table, T, R)[0]
        # 2R + a back distance from the ball on: on the ring of its ghost balls' distances.
        d = np.linalg.norm(xy - o)
        assert (
            min(
                abs(d - np.hypot(2 * R + b * np.cos(a), b * np.sin(a)))
                for b in PLACEMENT_BACKS
                for a in np.radians(PLACEMENT_ANGLES)
            )
            < 1e-9
        )
    # The straight-in rule's own spot family is among them (angle 0).
    assert 0.0 in PLACEMENT_ANGLES


def test_a_planner_places_where_its_search_values_the_shot_highest(monkeypatch):
    state = _ball_in_hand_state()
    agent = make_agent("mcts:max_steps=30,placement=3", noise="fastfiz")
    seen = []
    real = agent.plan_steps

    def recording(placed, table, rng):
        d, game = yield from real(placed, table, rng)
        seen.append((placed.balls[0].copy(), d.value))
        return d, game

    monkeypatch.setattr(agent, "plan_steps", recording)
    xy = agent.place(state, T, np.random.default_rng(0))
    assert len(seen) == 3  # the three spots its evaluator valued highest, each searched
    spots = placement_spots(state, T)
    for where, _ in seen:
        assert np.min(np.abs(spots - where).sum(1)) == 0  # each one of placement_spots
    best = max(seen, key=lambda s: s[1])[0]
    np.testing.assert_array_equal(xy, best)
    # placement=0 (and without noise, by default) is the straight-in rule of Agent.place.
    rule = Agent().place(state, T, None)
    for spec, noise in (("mcts:placement=0", "fastfiz"), ("mcts", None)):
        np.testing.assert_array_equal(make_agent(spec, noise=noise).place(state, T, None), rule)
    assert make_agent("mcts", noise="fastfiz").placement == NOISY_PLACEMENT
    assert make_agent("rl", noise="fastfiz").placement == NOISY_PLACEMENT


def test_placement_is_a_whole_number():
    for bad in ("-1", "1.5", "true"):
        with pytest.raises(ConfigError, match="option 'placement' must be a whole number"):
            make_agent(f"mcts:placement={bad}", noise="fastfiz")


def test_planned_ball_in_hand_side_by_side_plays_the_games_one_by_one():
    agent = make_agent("mcts:max_steps=30,placement=3", noise="fastfiz")
    games = _ball_in_hand_games(4, 3)
    alone = [play_run(agent, g, 4, "fastfiz", T) for g in games]
    together = play_runs(agent, games, 4, "fastfiz", T, side_by_side=3)
    assert [(r.run_out, r.pocketed, r.shots) for r in alone] == [
        (r.run_out, r.pocketed, r.shots) for r in together
    ]
