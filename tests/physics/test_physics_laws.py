"""Analytic laws of ball motion and impact that the simulator must reproduce."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers import R, simulate_one

from ninepool_ti.physics.kernels import layout as L
from ninepool_ti.physics.params import DEFAULT

DATA_DIR = Path(__file__).resolve().parents[1] / "data"

B = DEFAULT.ball
M_CUE = DEFAULT.cue.M


def ball_speed(V0, b=0.0):
    """Centre-ball launch speed of Alciatore TP A-30 with a vertical offset b (theta = 0)."""
    return 2 * V0 / (1 + B.m / M_CUE + 2.5 * b * b)


def states_after(res, kind):
    tr = res.trace
    n = int(tr.length[0])
    return [
        (tr.times[0, k], tr.events[0, k], tr.states[0, k])
        for k in range(n)
        if tr.events[0, k, 0] == kind
    ]


def test_centre_ball_slides_then_rolls_at_five_sevenths_and_stops_at_v2_over_2_ur_g():
    V0 = 0.5
    res = simulate_one({"cue": (0.6, 0.3)}, (V0, 90.0, 0, 0, 0), trace=True)
    v0 = ball_speed(V0)
    first = res.trace.states[0, 0, 0]
    assert first[7] == L.SLIDING
    assert np.hypot(first[2], first[3]) == pytest.approx(v0, rel=1e-12)
    trans = states_after(res, L.EV_TRANSITION)
    t_roll, _, s_all = trans[0]
    s_roll = s_all[0]
    assert s_roll[7] == L.ROLLING
    # |u| falls at 7/2 u_s g: rolling starts after 2 v0 / (7 u_s g) at 5/7 of the speed.
    assert t_roll == pytest.approx(2 * v0 / (7 * B.u_s * B.g), rel=1e-9)
    vr = np.hypot(s_roll[2], s_roll[3])
    assert vr == pytest.approx(5 / 7 * v0, rel=1e-9)
    d_slide = v0 * t_roll - 0.5 * B.u_s * B.g * t_roll**2
    d_roll = vr**2 / (2 * B.u_r * B.g)
    assert res.final_xy[0, 0, 1] - 0.3 == pytest.approx(d_slide + d_roll, rel=1e-9)
    assert res.final_xy[0, 0, 0] == pytest.approx(0.6, abs=1e-12)
    assert res.final_state[0, 0] == L.STATIONARY


def test_natural_roll_hit_rolls_at_once_and_stops_after_v2_over_2_ur_g():
    # A tip 2/5 R above centre gives exactly the rolling spin (TP A-30: h = 7/5 R).
    V0 = 0.4
    res = simulate_one({"cue": (0.3, 0.4)}, (V0, 90.0, 0, 0, 0.4), trace=True)
    assert res.trace.states[0, 0, 0, 7] == L.ROLLING
    v = ball_speed(V0, 0.4)
    assert res.final_xy[0, 0, 1] - 0.4 == pytest.approx(v * v / (2 * B.u_r * B.g), rel=1e-9)


@pytest.mark.parametrize("b", [-0.3, 0.3])
def test_draw_and_follow_head_on_hit_keeps_the_restitution_split(b):
    # Head on, the friction impulse is vertical: the centres' horizontal speeds split as
    # (1 - e)/2 and (1 + e)/2 of the cue ball's speed whatever its spin.
    # 0.24 m of travel: the draw has not worn off at impact (u_s = 0.2 eats it fast).
    res = simulate_one({"cue": (0.635, 0.8), "1": (0.635, 1.1)}, (1.5, 90.0, 0, 0, b), trace=True)
    (_, ev, s), *_ = states_after(res, L.EV_BALL_BALL)
    v_cue, v_obj = s[0, 3], s[1, 3]
    e = B.e_b
    assert v_cue / v_obj == pytest.approx((1 - e) / (1 + e), rel=1e-9)
    # Draw comes back, follow goes on: the final cue position says which spin it had.
    assert (res.final_xy[0, 0, 1] < 1.1 - 2 * R) == (b < 0)


def _stun_hit(cut_deg, V0=1.2, gap=1e-4):
    """Cue ball placed just short of contact so it is still stunned (no spin) at impact."""
    obj = np.array([0.635, 1.5])
    phi = 90.0
    # Ghost-ball offset for the cut: contact normal at cut_deg from the line of aim.
    c = np.radians(cut_deg)
    normal = np.array([np.sin(c), np.cos(c)])  # from the cue ball to the object ball at contact
    contact_cue = obj - 2 * R * normal
    start = contact_cue - np.array([0.0, gap])
    res = simulate_one({"cue": tuple(start), "1": tuple(obj)}, (V0, phi, 0, 0, 0), trace=True)
    (_, _, s), *_ = states_after(res, L.EV_BALL_BALL)
    return s, normal


def test_stun_head_on_stops_the_cue_ball_to_one_minus_e_over_two():
    s, _ = _stun_hit(0.0)
    v_obj = s[1, 3]
    v_in = v_obj * 2 / (1 + B.e_b)
    assert np.hypot(s[0, 2], s[0, 3]) == pytest.approx((1 - B.e_b) / 2 * v_in, rel=1e-6)


@pytest.mark.parametrize("cut", [15.0, 30.0, 45.0])
def test_stun_cut_separates_at_ninety_degrees_less_restitution_and_throw(cut):
    s, normal = _stun_hit(cut)
    vc, vo = s[0, 2:4], s[1, 2:4]
    ang = np.degrees(np.arccos(vc @ vo / np.linalg.norm(vc) / np.linalg.norm(vo)))
    # Expected: the cue ball keeps its tangential speed less the throw impulse and 1-e of half
    # its normal speed; the object ball takes (1+e)/2 of the normal speed plus the throw.
    v = np.linalg.norm(vc + vo)  # momentum: the incoming speed
    t_hat = np.array([normal[1], -normal[0]])
    vin = v * np.array([0.0, 1.0])
    vn, vt = vin @ normal, vin @ t_hat
    dvn = (1 + B.e_b) / 2 * vn
    slip = abs(vt)  # no spin at impact
    mu = DEFAULT.throw_a + DEFAULT.throw_b * np.exp(-DEFAULT.throw_c * slip)
    jt = min(mu * dvn, slip / 7) * np.sign(vt)
    cue = (vn - dvn) * normal + (vt - jt) * t_hat
    obj = dvn * normal + jt * t_hat
    want = np.degrees(np.arccos(cue @ obj / np.linalg.norm(cue) / np.linalg.norm(obj)))
    assert 80.0 < want < 90.0
    assert ang == pytest.approx(want, abs=0.02)
    # Throw: the object ball leaves off the line of centres, toward the cue ball's motion.
    throw = np.degrees(np.arctan2(vo @ t_hat, vo @ normal))
    assert 0.5 < throw * np.sign(vt) < 5.0


def test_rolling_half_ball_hit_deflects_the_cue_ball_about_thirty_degrees():
    # Half-ball hit: cut angle 30 deg; the cue ball arrives rolling (1.2 m of travel).
    obj = np.array([0.635, 1.9])
    normal = np.array([np.sin(np.radians(30)), np.cos(np.radians(30))])
    ghost = obj - 2 * R * normal
    start = ghost - np.array([0.0, 1.2])
    res = simulate_one({"cue": tuple(start), "1": tuple(obj)}, (0.8, 90.0, 0, 0, 0), trace=True)
    tr = res.trace
    bb = [k for k in range(int(tr.length[0])) if tr.events[0, k, 0] == L.EV_BALL_BALL][0]
    assert tr.states[0, bb - 1, 0, 7] == L.ROLLING
    # Direction once the cue ball rolls again.
    after = [
        k
        for k in range(bb + 1, int(tr.length[0]))
        if tr.events[0, k, 0] == L.EV_TRANSITION and tr.events[0, k, 1] == 0
    ]
    s = tr.states[0, after[0], 0]
    deflection = np.degrees(np.arctan2(abs(s[2]), s[3]))
    assert 27.0 < deflection < 36.0  # Alciatore's 30-degree rule (TP A-4: 33.7 deg, e = 1)


def _energy(states):
    m, r = B.m, B.R
    inertia = 0.4 * m * r * r
    on = states[..., 7] != L.POCKETED
    ke = 0.5 * m * (states[..., 2] ** 2 + states[..., 3] ** 2) + 0.5 * inertia * (
        states[..., 4] ** 2 + states[..., 5] ** 2 + states[..., 6] ** 2
    )
    return (ke * on).sum(-1)


# Cushion contact geometry (docs/physics.md). The nose is h - R above the ball's centre.
H_DZ = DEFAULT.cushion_height - R


def _rolling_into_cushion(start, aim_at, geometry):
    """A natural-roll ball from ``start`` toward ``aim_at`` into a frictionless cushion: its
    state just before the contact (rolling law) and just after it (the trace)."""
    params = DEFAULT.replace(ball=replace(B, f_c=0.0), cushion_geometry=geometry)
    d = np.subtract(aim_at, start)
    d /= np.hypot(*d)
    V0 = 0.8
    res = simulate_one(
        {"cue": start},
        (V0, np.degrees(np.arctan2(d[1], d[0])), 0, 0, 0.4),
        params=params,
        trace=True,
    )
    tr = res.trace
    assert tr.states[0, 0, 0, 7] == L.ROLLING
    t, ev, after = tr.times[0, 1], tr.events[0, 1], tr.states[0, 1, 0]
    v_in = (ball_speed(V0, 0.4) - B.u_r * B.g * t) * d
    return ev, v_in, after, params


@pytest.mark.parametrize("geometry", ["pooltool", "exact"])
def test_rail_contact_is_detected_and_resolved_with_one_geometry(geometry):
    # pooltool 0.6.0: contact with the centre at R from the nose line, normal from the line to
    # the centre, so tan(theta) = (h - R) / R. exact: the centre is at R from the nose edge in
    # 3-D, at sqrt(R^2 - (h - R)^2) horizontally, so sin(theta) = (h - R) / R.
    ev, v_in, after, params = _rolling_into_cushion((0.3, 0.6), (0.0, 0.6), geometry)
    assert ev[0] == L.EV_LINEAR_CUSHION
    det = R if geometry == "pooltool" else np.sqrt(R * R - H_DZ * H_DZ)
    assert after[0] == pytest.approx(det, abs=1e-12)
    cos2 = R * R / (R * R + H_DZ * H_DZ) if geometry == "pooltool" else 1 - (H_DZ / R) ** 2
    # Frictionless: the impulse is along the tilted normal, -(1 + e) v_n cos(theta) of it
    # horizontal (the vertical part is dropped, the ball stays on the cloth); spin unchanged.
    e = B.e_c
    assert after[2] == pytest.approx(-v_in[0] * ((1 + e) * cos2 - 1), rel=1e-12)
    assert after[3] == pytest.approx(0.0, abs=1e-12)
    assert after[4:7] == pytest.approx([-v_in[1] / R, v_in[0] / R, 0.0], abs=1e-9)


@pytest.mark.parametrize("geometry", ["pooltool", "exact"])
def test_jaw_contact_is_detected_and_resolved_with_one_geometry(geometry):
    # The jaw of the left side pocket's lower point (pooltool id 4t, a circle of radius r at
    # height h). pooltool: contact at R + r from its centre, normal from the centre (at height
    # h) to the ball's, tan(theta) = (h - R) / (R + r); exact: sin(theta) = (h - R) / R.
    from ninepool_ti import make_table

    table = make_table("9ft")
    q = table.jaw_ids.index("4t")
    jx, jy, r = table.jaws[q]
    ev, v_in, after, params = _rolling_into_cushion((0.3, 1.40), (jx, jy), geometry)
    assert (ev[0], ev[1]) == (L.EV_JAW, 0)
    det = R if geometry == "pooltool" else np.sqrt(R * R - H_DZ * H_DZ)
    assert np.hypot(after[0] - jx, after[1] - jy) == pytest.approx(det + r, abs=1e-12)
    nh = (after[:2] - (jx, jy)) / np.hypot(after[0] - jx, after[1] - jy)
    hz = R + r if geometry == "pooltool" else det
    cos2 = hz * hz / (hz * hz + H_DZ * H_DZ)
    vn = v_in @ nh
    want = v_in - (1 + B.e_c) * vn * cos2 * nh
    assert after[2:4] == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_kinetic_energy_never_increases_over_random_shots(random_batch):
    balls, on, act = random_batch
    from ninepool_ti import simulate_shots

    res = simulate_shots(balls[:300], on[:300], act[:300], trace=True)
    tr = res.trace
    worst = 0.0
    for n in range(300):
        k = int(tr.length[n])
        e = _energy(tr.states[n, :k])
        worst = max(worst, float(np.max(np.diff(e))) if k > 1 else 0.0)
    # The only allowed gain is the Zeno guard's minimal cushion rebound (layout.V_REBOUND_MIN).
    assert worst <= 0.5 * B.m * L.V_REBOUND_MIN**2 + 1e-12


def test_no_ball_ends_off_the_cloth_or_overlapping(random_batch, breaks_batch):
    from ninepool_ti import make_table, simulate_shots

    table = make_table("9ft")
    for balls, on, act in (random_batch, breaks_batch):
        res = simulate_shots(balls, on, act)
        assert not res.truncated.any()
        xy, keep = res.final_xy, res.on_table
        assert table.on_cloth(xy[keep], R, tol=1e-7).all()
        d = np.linalg.norm(xy[:, :, None] - xy[:, None, :], axis=-1)
        both = keep[:, :, None] & keep[:, None, :] & ~np.eye(10, dtype=bool)
        assert (d[both] >= 2 * R - 1e-7).all()
        assert (res.final_state[keep] == L.STATIONARY).all()


def test_regression_chase_overlap():
    # tests/data/regression_chase_overlap.json: a ball chasing another used to end inside it.
    import json

    from ninepool_ti import BALL_IDS

    case = json.loads((DATA_DIR / "regression_chase_overlap.json").read_text())
    res = simulate_one(case["balls"], case["action"])
    on = res.on_table[0]
    xy = res.final_xy[0]
    for i in range(10):
        for j in range(i + 1, 10):
            if on[i] and on[j]:
                assert np.hypot(*(xy[i] - xy[j])) >= 2 * R - 1e-9, (BALL_IDS[i], BALL_IDS[j])
    assert not res.truncated[0]


def test_regression_spin_back_into_rail():
    # tests/data/regression_spin_back_into_rail.json: a ball whose spin curved it back into
    # the rail it had just left crossed the cushion and ended off the table.
    import json

    from ninepool_ti import make_table

    case = json.loads((DATA_DIR / "regression_spin_back_into_rail.json").read_text())
    res = simulate_one(case["balls"], case["action"])
    on = res.on_table[0]
    assert make_table("9ft").on_cloth(res.final_xy[0][on], R, tol=1e-7).all()
    assert not res.truncated[0]


def test_a_ball_curving_back_into_the_rail_it_left_hits_it_again():
    # Heavy side/back spin and elevation near a rail: after the first bounce the sliding
    # friction turns the ball back into the same cushion (Taichi scans the quadratic path).
    from ninepool_ti import make_table, simulate_shots

    table = make_table("9ft")
    rng = np.random.default_rng(11)
    n = 8192  # before the fix, 2 of these 8192 cue balls crossed the rail
    balls = np.zeros((n, 10, 2))
    on = np.zeros((n, 10), bool)
    on[:, 0] = True
    # The cue ball 2-8 cm from a long or short rail, shot into it with heavy follow and a
    # raised cue: it bounces off with its topspin still driving it back at the rail.
    side = rng.integers(0, 4, n)
    off = rng.uniform(0.02, 0.08, n) + R
    along = rng.uniform(0.3, 0.7, n)
    x = np.where(side == 0, off, np.where(side == 1, table.w - off, along * table.w))
    y = np.where(side == 2, off, np.where(side == 3, table.l - off, along * table.l))
    balls[:, 0] = np.stack([x, y], 1)
    into = np.array([180.0, 0.0, 270.0, 90.0])[side]
    act = np.stack(
        [
            rng.uniform(1.0, 4.0, n),
            into + rng.uniform(-30, 30, n),
            rng.uniform(10.0, 40.0, n),
            rng.uniform(-0.2, 0.2, n),
            rng.uniform(0.3, 0.5, n),
        ],
        1,
    )
    r = np.hypot(act[:, 3], act[:, 4])
    act[:, 3:5] *= np.minimum(1.0, 0.49 / np.maximum(r, 1e-9))[:, None]
    res = simulate_shots(balls, on, act, table=table)
    keep = res.on_table
    off = ~table.on_cloth(res.final_xy[:, 0], R, tol=1e-7) & keep[:, 0]
    assert not off.any(), f"{off.sum()} of {n} cue balls ended off the cloth"
    assert not res.truncated.any()  # and no Zeno chain of returns hits the event cap


def test_a_shot_stopped_at_the_event_cap_says_so(breaks_batch):
    # The cap (PhysicsParams.max_events) ends a shot early: ShotResults.truncated flags it and
    # final_state shows the balls still moving where they were; uncapped, the same breaks
    # finish at rest.
    from ninepool_ti import simulate_shots

    balls, on, act = (a[:16] for a in breaks_batch)
    full = simulate_shots(balls, on, act)
    assert not full.truncated.any()
    assert np.isin(full.final_state, (L.STATIONARY, L.POCKETED)).all()
    cap = 6
    cut = simulate_shots(balls, on, act, params=DEFAULT.replace(max_events=cap))
    assert cut.truncated.all() and (cut.n_events == cap).all()
    moving = np.isin(cut.final_state, (L.SPINNING, L.SLIDING, L.ROLLING)).any(1)
    assert moving.all()
    assert (cut.t_total < full.t_total).all()
