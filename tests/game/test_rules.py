"""The WPA nine-ball rules of ``ninepool_ti.game.rules``, case by case (pure Python, no Taichi)."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from ninepool_ti.errors import InputError
from ninepool_ti.game import rules
from ninepool_ti.game.rules import (
    ShotContext,
    ShotSummary,
    Verdict,
    judge,
    judge_batch,
    reward,
    spot_position,
    summaries_from_results,
    valid_placement,
)
from ninepool_ti.physics.table import make_table

R = 0.028575
TABLE = make_table("9ft")
BREAK = ShotContext(is_break=True)
AFTER_BREAK = ShotContext(push_out_allowed=True)
PUSH = ShotContext(push_out=True, push_out_allowed=True)


def shot(first_hit=1, pocketed=(), rails=0, rail_after=False, lowest=1):
    return ShotSummary(
        first_hit=first_hit,
        pocketed=tuple(pocketed),
        object_balls_to_rail=rails,
        rail_after_contact=rail_after,
        lowest_on=lowest,
    )


def is_foul(v, foul):
    """A foul that passes the turn with ball in hand (and does not end the game)."""
    return (
        v.foul == foul
        and not v.legal
        and v.ball_in_hand
        and not v.continues
        and not v.game_over
        and v.winner is None
    )


# ----- the break (WPA 2.3) -----------------------------------------------------------------
def test_break_legal_by_a_pot_continues():
    v = judge(shot(first_hit=1, pocketed=(5,), rails=0, rail_after=False), BREAK)
    assert v == Verdict(legal=True, continues=True)
    assert not v.ball_in_hand and not v.spot_nine


def test_break_legal_by_four_rails_passes_the_turn():
    v = judge(shot(first_hit=1, rails=4, rail_after=True), BREAK)
    assert v.legal and v.foul is None
    assert not v.continues and not v.ball_in_hand and not v.game_over


def test_break_three_rails_and_no_pot_is_illegal():
    v = judge(shot(first_hit=1, rails=3, rail_after=True), BREAK)
    assert is_foul(v, "illegal_break")


def test_break_must_strike_the_one_first_even_with_a_pot():
    assert is_foul(judge(shot(first_hit=2, pocketed=(4,), rails=6), BREAK), "illegal_break")
    assert is_foul(judge(shot(first_hit=-1, rails=0), BREAK), "illegal_break")


def test_scratch_on_the_break():
    v = judge(shot(first_hit=1, pocketed=(0, 3), rails=5, rail_after=True), BREAK)
    assert is_foul(v, "scratch")
    # Scratch takes priority over a wrong first ball on the break too.
    assert judge(shot(first_hit=3, pocketed=(0,), rails=2), BREAK).foul == "scratch"


def test_nine_on_a_legal_break_wins():
    for pots in [(9,), (2, 9, 6)]:
        v = judge(shot(first_hit=1, pocketed=pots, rails=3), BREAK)
        assert v == Verdict(legal=True, game_over=True, winner="shooter")


def test_nine_on_a_foul_break_is_spotted():
    v = judge(shot(first_hit=1, pocketed=(9, 0), rails=4), BREAK)
    assert is_foul(v, "scratch") and v.spot_nine
    v = judge(shot(first_hit=2, pocketed=(9,), rails=4), BREAK)
    assert is_foul(v, "illegal_break") and v.spot_nine


def test_break_rules_only_apply_to_the_break():
    # Three balls to the rail after hitting the lowest is fine on an ordinary shot.
    assert judge(shot(first_hit=1, rails=3, rail_after=True)).legal


# ----- ordinary shots (WPA 6.1-6.3, 2.5) ---------------------------------------------------
def test_wrong_ball_first():
    v = judge(shot(first_hit=4, pocketed=(4,), rail_after=True, lowest=2))
    assert is_foul(v, "wrong_ball_first")
    assert not v.spot_nine


def test_no_contact():
    assert is_foul(judge(shot(first_hit=-1, rail_after=True, lowest=3)), "no_contact")


def test_no_rail_after_contact():
    v = judge(shot(first_hit=3, rails=0, rail_after=False, lowest=3))
    assert is_foul(v, "no_rail")


def test_a_rail_by_the_cue_ball_after_contact_counts():
    # No object ball reached a cushion (object_balls_to_rail 0), but the cue ball did.
    v = judge(shot(first_hit=3, rails=0, rail_after=True, lowest=3))
    assert v.legal and v.foul is None and not v.continues and not v.ball_in_hand


def test_object_balls_to_rail_alone_does_not_satisfy_the_rail_rule():
    # The rail rule looks at contacts after the first hit, not the break's rail count.
    assert judge(shot(first_hit=3, rails=2, rail_after=False, lowest=3)).foul == "no_rail"


def test_a_pot_without_a_rail_is_legal_and_continues():
    v = judge(shot(first_hit=2, pocketed=(2,), rail_after=False, lowest=2))
    assert v == Verdict(legal=True, continues=True)


def test_a_pot_of_another_ball_continues():
    v = judge(shot(first_hit=2, pocketed=(5,), rail_after=True, lowest=2))
    assert v.legal and v.continues and not v.game_over


def test_a_legal_miss_ends_the_turn_without_ball_in_hand():
    v = judge(shot(first_hit=2, rail_after=True, lowest=2))
    assert v == Verdict(legal=True, continues=False)


def test_scratch():
    v = judge(shot(first_hit=2, pocketed=(2, 0), rail_after=True, lowest=2))
    assert is_foul(v, "scratch")


def test_combination_on_the_nine_wins():
    v = judge(shot(first_hit=8, pocketed=(9,), rail_after=False, lowest=8))
    assert v == Verdict(legal=True, game_over=True, winner="shooter")


def test_early_nine_after_hitting_the_lowest_wins():
    for pots in [(9,), (3, 9), (9, 5)]:
        v = judge(shot(first_hit=3, pocketed=pots, rail_after=True, lowest=3))
        assert v.game_over and v.winner == "shooter" and v.legal and not v.continues


def test_nine_with_the_wrong_ball_first_is_a_foul_and_spotted():
    v = judge(shot(first_hit=9, pocketed=(9,), rail_after=True, lowest=3))
    assert is_foul(v, "wrong_ball_first") and v.spot_nine


def test_nine_with_a_scratch_is_spotted():
    v = judge(shot(first_hit=3, pocketed=(9, 0), rail_after=True, lowest=3))
    assert is_foul(v, "scratch") and v.spot_nine


@pytest.mark.parametrize(
    "s, foul",
    [
        # scratch > no_contact > wrong_ball_first > no_rail
        (shot(first_hit=-1, pocketed=(0,), rail_after=False, lowest=2), "scratch"),
        (shot(first_hit=5, pocketed=(0,), rail_after=False, lowest=2), "scratch"),
        (shot(first_hit=2, pocketed=(0,), rail_after=False, lowest=2), "scratch"),
        (shot(first_hit=-1, rail_after=False, lowest=2), "no_contact"),
        (shot(first_hit=5, rail_after=False, lowest=2), "wrong_ball_first"),
    ],
)
def test_foul_priority(s, foul):
    assert judge(s).foul == foul


# ----- three consecutive fouls (WPA 6.14) --------------------------------------------------
def test_second_foul_does_not_lose():
    v = judge(shot(first_hit=-1, lowest=2), ShotContext(fouls_in_a_row=1))
    assert is_foul(v, "no_contact")


def test_third_foul_loses():
    v = judge(shot(first_hit=-1, lowest=2), ShotContext(fouls_in_a_row=2))
    assert v == Verdict(legal=False, foul="no_contact", game_over=True, winner="opponent")
    # Even when the 9 drops on that foul.
    v = judge(shot(first_hit=5, pocketed=(9,), lowest=2), ShotContext(fouls_in_a_row=2))
    assert v.game_over and v.winner == "opponent" and v.foul == "wrong_ball_first"
    assert not v.spot_nine and not v.ball_in_hand


def test_a_legal_shot_after_two_fouls_is_judged_normally():
    v = judge(shot(first_hit=2, pocketed=(2,), lowest=2), ShotContext(fouls_in_a_row=2))
    assert v == Verdict(legal=True, continues=True)


def test_fouls_in_a_row_out_of_range_raises():
    with pytest.raises(InputError):
        ShotContext(fouls_in_a_row=3)
    with pytest.raises(InputError):
        ShotContext(fouls_in_a_row=-1)


# ----- push-out (WPA 2.4, 2.6) -------------------------------------------------------------
def test_push_out_needs_no_contact_and_no_rail_and_passes_the_turn():
    for s in [shot(first_hit=-1, lowest=1), shot(first_hit=6, lowest=1)]:
        v = judge(s, PUSH)
        assert v == Verdict(legal=True)
        assert not v.continues and not v.ball_in_hand and not v.spot_nine


def test_push_out_pots_stay_down_but_the_nine_is_spotted_and_does_not_win():
    v = judge(shot(first_hit=4, pocketed=(4,), lowest=1), PUSH)
    assert v == Verdict(legal=True)  # no continuation, nothing spotted
    v = judge(shot(first_hit=1, pocketed=(9, 3), rail_after=True, lowest=1), PUSH)
    assert v.legal and not v.game_over and v.winner is None and v.spot_nine
    assert not v.continues


def test_scratch_on_a_push_out_is_a_foul():
    v = judge(shot(first_hit=-1, pocketed=(0, 9), lowest=1), PUSH)
    assert is_foul(v, "scratch") and v.spot_nine


def test_push_out_only_right_after_the_break():
    with pytest.raises(InputError):
        ShotContext(push_out=True)
    with pytest.raises(InputError):
        ShotContext(push_out=True, push_out_allowed=True, is_break=True)


def test_undeclared_push_out_is_an_ordinary_shot():
    assert judge(shot(first_hit=6, lowest=1), AFTER_BREAK).foul == "wrong_ball_first"


# ----- reward ------------------------------------------------------------------------------
def test_reward_values():
    assert reward(judge(shot(first_hit=3, pocketed=(9,), lowest=3))) == 1.0
    assert reward(judge(shot(first_hit=3, pocketed=(3,), lowest=3))) == 0.0
    assert reward(judge(shot(first_hit=3, rail_after=True, lowest=3))) == -1.0  # miss
    assert reward(judge(shot(first_hit=4, rail_after=True, lowest=3))) == -1.0  # foul
    assert reward(judge(shot(first_hit=-1, lowest=3), ShotContext(fouls_in_a_row=2))) == -1.0
    assert reward(judge(shot(first_hit=1, pocketed=(4,)), PUSH)) == -1.0
    assert reward(judge(shot(first_hit=1, pocketed=(9,), rails=4), BREAK)) == 1.0


def test_verdict_to_dict_is_json_ready():
    v = judge(shot(first_hit=9, pocketed=(9,), lowest=3))
    d = v.to_dict()
    assert set(d) == {
        "legal",
        "foul",
        "continues",
        "game_over",
        "winner",
        "ball_in_hand",
        "spot_nine",
    }
    assert json.loads(json.dumps(d)) == d
    assert d["foul"] == "wrong_ball_first" and d["spot_nine"] is True and d["legal"] is False


def test_summary_validates_ball_numbers():
    for kw in [
        {"first_hit": 0},
        {"first_hit": 10},
        {"pocketed": (10,)},
        {"pocketed": (3, 3)},
        {"lowest": 0},
    ]:
        with pytest.raises(InputError):
            shot(**kw)
    assert shot(pocketed=np.array([0, 4])).pocketed == (0, 4)


# ----- spotting (WPA 1.4) ------------------------------------------------------------------
def layout(*xy):
    """[10, 2] balls and on_table with balls 0, 1, ... at the given centres."""
    balls = np.zeros((10, 2))
    on = np.zeros(10, bool)
    for i, p in enumerate(xy):
        balls[i] = p
        on[i] = True
    return balls, on


FS = TABLE.foot_spot
X0 = TABLE.w / 2


def test_spot_on_the_free_foot_spot():
    balls, on = layout((0.3, 0.5), (0.2, 2.0))
    assert spot_position(balls, on, TABLE, R) == pytest.approx(FS)
    # A ball just touching the foot spot position leaves it free.
    balls, on = layout((0.3, 0.5), (X0 + 2 * R, FS[1]))
    assert spot_position(balls, on, TABLE, R) == pytest.approx(FS)
    # Balls that are not on the table are ignored.
    balls[1] = FS
    on[1] = False
    assert spot_position(balls, on, TABLE, R) == pytest.approx(FS)


def test_spot_behind_a_ball_on_the_foot_spot():
    balls, on = layout((0.3, 0.5), FS)
    p = spot_position(balls, on, TABLE, R)
    assert p == pytest.approx([X0, FS[1] + 2 * R])
    # An off-axis blocker: the spotted ball ends up touching it, behind the spot.
    dx = 0.8 * R
    balls, on = layout((0.3, 0.5), (X0 + dx, FS[1] + 0.5 * R))
    p = spot_position(balls, on, TABLE, R)
    assert p[0] == pytest.approx(X0)
    assert p[1] == pytest.approx(FS[1] + 0.5 * R + np.sqrt(4 * R * R - dx * dx))
    assert np.linalg.norm(p - balls[1]) == pytest.approx(2 * R)


def test_spot_skips_a_chain_of_blockers_behind():
    # Two balls on the string, 3R apart: the gap between them is too small for a ball.
    balls, on = layout((0.3, 0.5), FS, (X0, FS[1] + 3 * R))
    p = spot_position(balls, on, TABLE, R)
    assert p == pytest.approx([X0, FS[1] + 5 * R])


def test_spot_in_front_when_the_string_behind_is_blocked():
    behind = [(X0, FS[1] + 3 * R * k) for k in range(8)]  # to the foot rail
    assert behind[-1][1] + 2 * R > TABLE.l - R  # no room left at the rail
    balls, on = layout((0.3, 0.5), *behind)
    p = spot_position(balls, on, TABLE, R)
    assert p == pytest.approx([X0, FS[1] - 2 * R])
    # The nearest free point in front, not any free point in front.
    balls, on = layout((0.3, 0.5), *behind, (X0, FS[1] - 10 * R))
    assert spot_position(balls, on, TABLE, R) == pytest.approx([X0, FS[1] - 2 * R])
    # And past a further blocker in front of the spot.
    balls, on = layout((0.3, 0.5), *behind, (X0, FS[1] - 3.5 * R))
    p = spot_position(balls, on, TABLE, R)
    assert p == pytest.approx([X0, FS[1] - 5.5 * R])


def test_spotted_position_is_free_and_on_the_cloth():
    rng = np.random.default_rng(3)
    for _ in range(20):
        balls = np.column_stack(
            [X0 + rng.normal(0, 1.5 * R, 10), FS[1] + rng.uniform(-0.3, 0.6, 10)]
        )
        on = rng.random(10) < 0.7
        on[9] = False
        keep = np.ones(10, bool)  # drop overlapping balls so the layout is physical
        for i in range(10):
            for j in range(i):
                if keep[j] and on[j] and np.linalg.norm(balls[i] - balls[j]) < 2 * R:
                    keep[i] = False
        on &= keep
        p = spot_position(balls, on, TABLE, R)
        assert p[0] == pytest.approx(X0)
        assert TABLE.on_cloth(p[None], R)[0]
        assert (np.linalg.norm(balls[on] - p, axis=1) >= 2 * R - 1e-9).all()


# ----- ball in hand (WPA 1.5) --------------------------------------------------------------
def test_valid_placement():
    balls, on = layout((0.4, 0.4), (0.6, 1.5), (0.9, 0.3))
    assert valid_placement((0.6, 1.0), balls, on, TABLE, R) == (True, "ok")
    # Overlapping an object ball; touching is allowed.
    ok, why = valid_placement((0.6 + R, 1.5), balls, on, TABLE, R)
    assert not ok and "1" in why
    assert valid_placement((0.6 + 2 * R, 1.5), balls, on, TABLE, R)[0]
    # The cue ball's own old position does not block it.
    assert valid_placement((0.4, 0.4), balls, on, TABLE, R)[0]
    # Off the cloth: too close to a cushion, or in a pocket.
    assert valid_placement((0.5 * R, 1.0), balls, on, TABLE, R) == (False, "off the cloth")
    assert not valid_placement(TABLE.pockets[0, :2], balls, on, TABLE, R)[0]


def test_valid_placement_behind_the_head_string_for_the_break():
    balls, on = layout((0.4, 0.4), (0.6, 1.9))
    kitchen = TABLE.l / 4
    assert valid_placement((0.6, kitchen), balls, on, TABLE, R, behind_head_string=True)[0]
    ok, why = valid_placement((0.6, kitchen + 0.01), balls, on, TABLE, R, behind_head_string=True)
    assert not ok and "head string" in why
    assert valid_placement((0.6, kitchen + 0.01), balls, on, TABLE, R)[0]


def test_valid_placement_rejects_malformed_xy():
    balls, on = layout((0.4, 0.4))
    with pytest.raises(InputError):
        valid_placement((0.1, 0.2, 0.3), balls, on, TABLE, R)
    with pytest.raises(InputError):
        valid_placement((np.nan, 0.2), balls, on, TABLE, R)


# ----- from simulator results --------------------------------------------------------------
def fake_results():
    n = 3
    r = SimpleNamespace(
        first_hit=np.array([1, -1, 5], np.int8),
        pocket=np.full((n, 10), -1, np.int8),
        pocket_time=np.full((n, 10), -1.0),
        cushion_hits=np.zeros((n, 10), np.int32),
        rail_after_contact=np.zeros((n, 10), np.int32),
    )
    # Shot 0 (break): 9 drops at t=1.2, then the 3 at t=2.0; 4 object balls and the cue
    # ball touch cushions.
    r.pocket[0, 9], r.pocket_time[0, 9] = 5, 1.2
    r.pocket[0, 3], r.pocket_time[0, 3] = 0, 2.0
    r.cushion_hits[0, [0, 2, 4, 6, 8]] = [3, 1, 2, 1, 1]
    r.rail_after_contact[0, 0] = 1
    # Shot 1: nothing hit; the cue ball scratches after a cushion (before any contact).
    r.pocket[1, 0], r.pocket_time[1, 0] = 2, 3.0
    r.cushion_hits[1, 0] = 1
    # Shot 2: the 5 hits a cushion after contact.
    r.cushion_hits[2, 5] = 1
    r.rail_after_contact[2, 5] = 1
    on = np.ones((n, 10), bool)
    on[2, 1:4] = False  # before shot 2 the 1, 2 and 3 are down: the 4 is lowest
    return r, on


def test_summaries_from_results():
    r, on = fake_results()
    s = summaries_from_results(r, on)
    assert s[0] == ShotSummary(
        first_hit=1, pocketed=(9, 3), object_balls_to_rail=4, rail_after_contact=True, lowest_on=1
    )
    assert s[1] == ShotSummary(
        first_hit=-1, pocketed=(0,), object_balls_to_rail=0, rail_after_contact=False, lowest_on=1
    )
    assert s[2] == ShotSummary(
        first_hit=5, pocketed=(), object_balls_to_rail=1, rail_after_contact=True, lowest_on=4
    )


def test_summaries_from_results_rejects_bad_input():
    r, on = fake_results()
    with pytest.raises(InputError):
        summaries_from_results(r, on[:2])
    on[1, 1:] = False
    with pytest.raises(InputError) as e:
        summaries_from_results(r, on)
    assert e.value.shot_id == 1


def test_judge_batch():
    r, on = fake_results()
    ctxs = [BREAK, ShotContext(), ShotContext(fouls_in_a_row=1)]
    v = judge_batch(r, on, ctxs)
    assert v[0] == Verdict(legal=True, game_over=True, winner="shooter")
    assert is_foul(v[1], "scratch")
    assert is_foul(v[2], "wrong_ball_first")
    # One context for every shot.
    v = judge_batch(r, on, ShotContext())
    assert v[0].winner == "shooter" and v[2].foul == "wrong_ball_first"
    with pytest.raises(InputError):
        judge_batch(r, on, ctxs[:2])


def random_results(n, rng):
    """n random shot records: random first contact, drops, rails after contact and balls on."""
    on = rng.random((n, 10)) < 0.6
    on[:, 0] = True
    on[np.arange(n), rng.integers(1, 10, n)] = True  # an object ball is always on
    r = SimpleNamespace(
        first_hit=rng.choice([-1, 1, 2, 3, 4, 5, 6, 7, 8, 9], n).astype(np.int8),
        pocket=np.where((rng.random((n, 10)) < 0.15) & on, rng.integers(0, 6, (n, 10)), -1),
        pocket_time=rng.random((n, 10)),
        cushion_hits=rng.integers(0, 3, (n, 10)),
        rail_after_contact=(rng.random((n, 10)) < 0.1).astype(np.int32),
    )
    lowest = on[:, 1:].argmax(1) + 1
    hit_lowest = rng.random(n) < 0.5  # most random first hits would be fouls
    r.first_hit[hit_lowest] = lowest[hit_lowest]
    return r, on


def test_rewards_batch_matches_judge_shot_by_shot():
    # The vectorised referee the search uses must agree with judge() on every ordinary shot,
    # whatever the foul count before it.
    r, on = random_results(4000, np.random.default_rng(0))
    rewards, continues = rules.rewards_batch(r, on)
    for ctx in (ShotContext(), ShotContext(fouls_in_a_row=2)):
        verdicts = judge_batch(r, on, ctx)
        np.testing.assert_array_equal(rewards, [reward(v) for v in verdicts])
        np.testing.assert_array_equal(continues, [v.continues for v in verdicts])
    # The sample covers every outcome: wins, continuing pots, fouls and plain misses.
    assert set(np.unique(rewards)) == {-1.0, 0.0, 1.0}
    kinds = {v.foul for v in judge_batch(r, on)}
    assert {None, "scratch", "no_contact", "wrong_ball_first", "no_rail"} <= kinds


def test_break_fouls_batch_matches_judge_break_by_break():
    # The batched environment's referee of its resets' breaks must agree with judge().
    r, on = random_results(4000, np.random.default_rng(1))
    on[:] = True  # breaks start from a full rack
    lowest = np.ones(len(on), np.int8)
    r.first_hit[r.first_hit > 0] = np.where(np.random.default_rng(2).random(4000) < 0.7, 1, 3)[
        r.first_hit > 0
    ]
    r.cushion_hits = np.random.default_rng(3).integers(0, 2, (4000, 10))
    fouled = rules.break_fouls_batch(r, on)
    verdicts = judge_batch(r, on, BREAK)
    np.testing.assert_array_equal(fouled, [v.foul is not None for v in verdicts])
    np.testing.assert_array_equal(fouled, [v.ball_in_hand for v in verdicts])
    assert 0.2 < fouled.mean() < 0.9 and (r.first_hit == lowest).any()
    kinds = {v.foul for v in verdicts}
    assert {None, "scratch", "illegal_break"} <= kinds


def test_rewards_batch_wpa_cases():
    r, on = fake_results()
    rewards, continues = rules.rewards_batch(r, on)
    # Shot 0 as an ordinary shot: the 1 first, the 9 drops -> win (WPA 2.5).
    # Shot 1: a scratch (6.1) -> -1. Shot 2: the 5 hit first with the 4 lowest (6.2) -> -1.
    np.testing.assert_array_equal(rewards, [1.0, -1.0, -1.0])
    np.testing.assert_array_equal(continues, [False, False, False])
    on[1, 1:] = False
    with pytest.raises(InputError) as e:
        rules.rewards_batch(r, on)
    assert e.value.shot_id == 1
