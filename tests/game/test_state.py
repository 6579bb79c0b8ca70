"""The game state machine applies the rules' verdicts to real simulated shots."""

import numpy as np
import pytest

from ninepool_ti import InputError, make_table
from ninepool_ti.game.state import GameState, new_game, place_cue_ball, play_shot

T = make_table("9ft")
R = 0.028575


def _state(pos, **kw):
    balls = np.zeros((10, 2))
    on = np.zeros(10, bool)
    for i, xy in pos.items():
        balls[i] = xy
        on[i] = True
    return GameState(balls=balls, on_table=on, is_break=False, **kw)


def _straight_in(obj, pocket_idx, back=0.5):
    p = T.pockets[pocket_idx, :2]
    u = (p - obj) / np.linalg.norm(p - obj)
    cue = obj - (2 * R + back) * u
    return cue, np.degrees(np.arctan2(u[1], u[0]))


def test_a_legal_pot_keeps_the_turn_and_a_miss_passes_it():
    obj = np.array([1.0, 2.2])
    cue, phi = _straight_in(obj, 5)
    s = _state({0: cue, 1: obj, 5: (0.3, 0.5)})
    nxt, rec = play_shot(s, [1.5, phi, 0, 0, -0.3], table=T)
    assert rec.verdict.legal and rec.verdict.continues and rec.reward == 0.0
    assert nxt.shooter == 0 and not nxt.on_table[1] and nxt.ball_on == 5
    nxt, rec = play_shot(s, [1.5, phi + 8, 0, 0, 0], table=T)
    assert not rec.verdict.continues and rec.reward == -1.0 and nxt.shooter == 1


def test_pocketing_the_nine_legally_wins_and_on_a_foul_it_is_spotted():
    obj = np.array([1.0, 2.2])
    cue, phi = _straight_in(obj, 5)
    s = _state({0: cue, 9: obj, 3: (0.3, 0.5)})
    # Wrong ball first: the 3 is the ball on, so potting the 9 is a foul and the 9 comes back.
    nxt, rec = play_shot(s, [1.5, phi, 0, 0, -0.3], table=T)
    assert rec.verdict.foul == "wrong_ball_first" and rec.verdict.spot_nine
    assert nxt.on_table[9] and nxt.ball_in_hand and nxt.shooter == 1 and nxt.fouls == (1, 0)
    assert nxt.balls[9] == pytest.approx(T.foot_spot)
    s = _state({0: cue, 9: obj})
    nxt, rec = play_shot(s, [1.5, phi, 0, 0, -0.3], table=T)
    assert nxt.over and nxt.winner == 0 and rec.reward == 1.0


def test_a_scratch_gives_ball_in_hand():
    obj = np.array([1.0, 2.2])
    cue, phi = _straight_in(obj, 5, back=0.3)
    s = _state({0: cue, 1: obj, 4: (0.3, 0.5)})
    # Hard follow sends the cue ball after the 1 into the pocket.
    nxt, rec = play_shot(s, [3.0, phi, 0, 0, 0.5], table=T)
    assert rec.verdict.foul == "scratch"
    assert nxt.ball_in_hand and not nxt.on_table[0] and nxt.shooter == 1
    with pytest.raises(InputError):
        play_shot(nxt, [1.0, 0, 0, 0, 0], table=T)
    placed = place_cue_ball(nxt, (0.6, 1.0), T)
    assert placed.on_table[0] and not placed.ball_in_hand


def test_the_break_must_be_placed_behind_the_head_string():
    s = new_game(np.random.default_rng(0), T)
    assert s.is_break and s.ball_in_hand
    with pytest.raises(InputError, match="head string"):
        place_cue_ball(s, (0.6, 1.0), T)
    s = place_cue_ball(s, (0.6, 0.4), T)
    nxt, rec = play_shot(s, [7.5, 90 + np.degrees(np.arctan2(0, 1)) * 0, 0, 0, 0], table=T)
    assert rec.results.first_hit[0] >= 1
    assert nxt.push_out_allowed and not nxt.is_break
