"""Massé and near-cushion shots: every ball ends on the cloth or in a pocket, and no ball passes
into a cushion on the way (the cushion roots are found under any curve, from any start).

``masse_near_cushions`` draws, from a seed, high-elevation (massé) shots with the cue ball frozen
on or near a rail, a pocket wall or a jaw, or in a pocket mouth: its spin curves it hard, back
into the nose it leaves or round a jaw into the next one. ``cushion_penetration`` measures from
a trace how far any ball's centre ever came inside the contact distance of a nose or jaw, or
left the outline, with numpy alone (not the kernel's root finders).
"""

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import shot_arrays

from ninepool_ti import make_table, simulate_shots
from ninepool_ti.physics import DEFAULT
from ninepool_ti.physics.kernels import layout as L
from ninepool_ti.physics.shots import Trace, validate
from ninepool_ti.physics.table import PLACE_OK

DATA_DIR = Path(__file__).resolve().parents[1] / "data"
TABLE = make_table("9ft")
PENETRATION_TOL = 1e-6  # m
R, US, UR, G = DEFAULT.ball.R, DEFAULT.ball.u_s, DEFAULT.ball.u_r, DEFAULT.ball.g
# Shots the family found before the fix (each file's "bug" says what went wrong).
REGRESSIONS = [
    "regression_return_to_a_nose_from_beyond_its_end.json",
    "regression_masse_frozen_on_a_rail_leaves_the_table.json",
    "regression_masse_from_a_corner_mouth_through_the_top_rail.json",
    "regression_pocket_wall_met_from_its_back_side.json",
]


def masse_near_cushions(n, rng, table, clearance, theta=(60.0, 89.9), v0=(5.0, 10.0)):
    """``n`` legal shots (balls [n, 10, 2], on_table [n, 10], actions [n, 5]).

    A third of the cue balls sit near a nose (a rail or a pocket wall), a third near a jaw:
    half of those at ``clearance`` (the contact distance: frozen), the rest up to 2 cm
    farther. The last third lie anywhere in or near a pocket mouth. theta and V0 are uniform
    in the given ranges, phi over the full circle, the tip offset uniform over the miscue disc
    (radius 0.6). Object balls: each of the nine is on the table with probability 1/2,
    uniform over the cloth, dropped where it would overlap a ball placed before it.
    """
    lin, jaws, sides = table.linear, table.jaws, table.nose_sides
    balls = np.zeros((0, 10, 2))
    on = np.zeros((0, 10), bool)
    while len(balls) < n:
        m = 2 * (n - len(balls)) + 64
        gap = np.where(rng.random(m) < 0.5, 0.0, rng.uniform(0.0, 0.02, m))
        k = rng.integers(0, len(lin), m)
        p1, d = lin[k, :2], lin[k, 2:] - lin[k, :2]
        cloth = sides[k, None] * np.stack([-d[:, 1], d[:, 0]], 1) / np.hypot(*d.T)[:, None]
        at_nose = p1 + rng.random(m)[:, None] * d + cloth * (clearance + gap)[:, None]
        j = rng.integers(0, len(jaws), m)
        ang = rng.uniform(0.0, 2 * np.pi, m)
        at_jaw = (
            jaws[j, :2]
            + np.stack([np.cos(ang), np.sin(ang)], 1) * (jaws[j, 2] + clearance + gap)[:, None]
        )
        q = rng.integers(0, len(table.pockets), m)
        half = table.pockets[q, 2:] + 2 * R
        in_mouth = table.pockets[q, :2] + rng.uniform(-1.0, 1.0, (m, 2)) * half
        pick = rng.integers(0, 3, m)[:, None]
        cue = np.where(pick == 0, at_nose, np.where(pick == 1, at_jaw, in_mouth))
        keep = table.placement(cue, clearance) == PLACE_OK
        cue = cue[keep]
        m = len(cue)
        b = np.zeros((m, 10, 2))
        b[:, 0] = cue
        b[:, 1:] = [R, R] + rng.random((m, 9, 2)) * [table.w - 2 * R, table.l - 2 * R]
        o = np.zeros((m, 10), bool)
        o[:, 0] = True
        want = rng.random((m, 9)) < 0.5
        for i in range(1, 10):
            dist = np.linalg.norm(b[:, :i] - b[:, i : i + 1], axis=-1)
            o[:, i] = want[:, i - 1] & ~((dist < 2 * R + 1e-6) & o[:, :i]).any(1)
        balls = np.concatenate([balls, b])[:n]
        on = np.concatenate([on, o])[:n]
    r = 0.6 * (1 - 1e-9) * np.sqrt(rng.random(n))
    ang = rng.uniform(0.0, 2 * np.pi, n)
    actions = np.stack(
        [
            rng.uniform(*v0, n),
            rng.uniform(0.0, 360.0, n),
            rng.uniform(*theta, n),
            r * np.cos(ang),
            r * np.sin(ang),
        ],
        1,
    )
    return balls, on, actions


def _positions(states, t, params):
    """[K, 2] centres of balls in trace states [K, 8] after t [K] seconds (sliding or rolling;
    Leckie & Greenspan 2006, the laws of physics/kernels/motion.py)."""
    b = params.ball
    r, v, w = states[:, :2], states[:, 2:4], states[:, 4:7]
    sliding = np.round(states[:, 7]) == L.SLIDING
    u = np.where(
        sliding[:, None], np.stack([v[:, 0] - b.R * w[:, 1], v[:, 1] + b.R * w[:, 0]], 1), v
    )
    un = np.hypot(u[:, 0], u[:, 1])
    mu = np.where(sliding, b.u_s, b.u_r) * b.g
    # Each piece ends at the ball's next event, its transition at the latest.
    t_end = np.where(sliding, 2 * un / (7 * b.u_s * b.g), un / (b.u_r * b.g))
    t = np.minimum(t, t_end)[:, None]
    uh = u / np.where(un > 0, un, 1.0)[:, None]
    return r + v * t - 0.5 * mu[:, None] * t * t * uh


def _gap(p, table, clearance):
    """[K] how far each centre is from touching a cushion (m): its distance to the nearest nose
    or jaw less the contact distance, or -1 where it lies outside the outline."""
    out = (
        np.minimum.reduce([p[:, 0], table.w - p[:, 0], p[:, 1], table.l - p[:, 1]]) - clearance
    )  # noses and jaws lie outside the nose rectangle: a lower bound inside it
    rim = out < 0.01
    q = p[rim]
    lin, jaws = table.linear, table.jaws
    p1, d = lin[:, :2], lin[:, 2:] - lin[:, :2]
    s = np.clip(((q[:, None] - p1) * d).sum(-1) / (d * d).sum(-1), 0.0, 1.0)
    dl = np.linalg.norm(q[:, None] - (p1 + s[..., None] * d), axis=-1).min(1)
    dj = (np.linalg.norm(q[:, None] - jaws[:, :2], axis=-1) - jaws[:, 2]).min(1)
    g = np.minimum(dl, dj) - clearance
    out[rim] = np.where(table.inside_outline(q), g, -1.0)
    return out


def _sample(span, speed, spacing):
    """Times every ``spacing`` metres of travel or less along pieces of duration ``span`` [P]
    at speeds up to ``speed`` [P]: (piece index [K], time [K])."""
    m = np.maximum(np.ceil(speed * span / spacing).astype(np.int64), 1) + 1
    piece = np.repeat(np.arange(len(span)), m)
    j = np.arange(m.sum()) - (np.cumsum(m) - m)[piece]
    return piece, span[piece] * j / (m[piece] - 1)


def _depth(shot, states, piece, t, table, params, worst, chunk=250_000):
    """Gaps at the sampled times; the deepest intrusion of each shot goes into ``worst``."""
    g = np.empty(len(t))
    for a in range(0, len(t), chunk):
        z = slice(a, a + chunk)
        pos = _positions(states[piece[z]], t[z], params)
        g[z] = _gap(pos, table, params.cushion_clearance)
    np.maximum.at(worst, shot[piece], np.where(g < -0.5, 1.0, -g))
    return g


def cushion_penetration(trace, table, params, step=4e-3, tol=1e-7):
    """[N] deepest intrusion (m) of any ball's centre inside the contact distance of a nose or
    a jaw along the traced paths (0 if none; 1 for a ball that left the outline), to ``tol``.

    Each piece of path between two events is sampled every ``step`` metres of travel or less:
    the gap moves no faster than the ball, so wherever two neighbouring samples are a step or
    more clear, so is the path between them. Where a sample came within a step, the piece is
    sampled again at a time step dt with (a + v^2 / c) dt^2 / 8 <= tol, for a the ball's
    acceleration, v its largest speed and c the contact distance: that bounds the gap's second
    derivative in time, so the samples' minimum is within tol of the path's.
    """
    b = params.ball
    clearance = params.cushion_clearance
    m_len = trace.times.shape[1]
    live = np.arange(m_len - 1)[None, :] < trace.length[:, None] - 1
    span = np.where(live, trace.times[:, 1:] - trace.times[:, :-1], 0.0)
    st = trace.states[:, :-1]  # [N, M-1, 10, 8]: each ball from one event to the next
    moving = np.isin(np.round(st[..., 7]), (L.SLIDING, L.ROLLING)) & (span[..., None] > 0)
    shot = np.nonzero(moving)[0]
    states = st[moving]
    span = np.broadcast_to(span[..., None], moving.shape)[moving]
    sliding = np.round(states[:, 7]) == L.SLIDING
    accel = np.where(sliding, b.u_s, b.u_r) * b.g
    # Sliding friction can speed a spinning ball up: bound the speed by it.
    speed = np.hypot(states[:, 2], states[:, 3]) + np.where(sliding, accel * span, 0.0)
    worst = np.zeros(trace.times.shape[0])
    piece, t = _sample(span, speed, step)
    g = _depth(shot, states, piece, t, table, params, worst)
    near = g < step
    sel = np.unique(piece[near])
    lo = np.full(len(span), np.inf)
    hi = np.full(len(span), -np.inf)
    np.minimum.at(lo, piece[near], t[near])
    np.maximum.at(hi, piece[near], t[near])
    dt = span / np.maximum(np.ceil(speed * span / step), 1)  # the first pass's time step
    t0 = np.maximum(lo[sel] - dt[sel], 0.0)
    t1 = np.minimum(hi[sel] + dt[sel], span[sel])
    dt_fine = np.sqrt(8.0 * tol / (accel[sel] + speed[sel] ** 2 / clearance))
    piece, t = _sample(t1 - t0, 1.0 / dt_fine, 1.0)
    _depth(shot, states, sel[piece], t0[piece] + t, table, params, worst)
    return np.maximum(worst, 0.0)


def assert_all_rest_on_the_cloth(res, params, table=TABLE):
    """Every ball not pocketed rests where a ball can rest (Table.placement) and none of the
    shots stopped at the event cap."""
    assert not res.truncated.any()
    keep = res.on_table
    assert (res.final_state[keep] == L.STATIONARY).all()
    place = table.placement(res.final_xy[keep], params.cushion_clearance)
    bad = np.nonzero(place != PLACE_OK)[0]
    shots = np.nonzero(keep)[0][bad]
    assert len(bad) == 0, f"{len(bad)} balls off the cloth, first in shot {shots[:5]}"


def family_result(n, seed, params=DEFAULT):
    balls, on, act = masse_near_cushions(
        n, np.random.default_rng(seed), TABLE, params.cushion_clearance
    )
    return balls, on, act, simulate_shots(balls, on, act, params=params)


def test_the_family_is_what_it_says():
    balls, on, act = masse_near_cushions(
        4000, np.random.default_rng(0), TABLE, DEFAULT.cushion_clearance
    )
    assert (TABLE.placement(balls[on], DEFAULT.cushion_clearance) == PLACE_OK).all()
    gap = TABLE.clearance(balls[:, 0]) - DEFAULT.cushion_clearance
    assert (np.abs(gap) < 1e-12).mean() > 0.25  # frozen on a nose or a jaw
    x, y = balls[:, 0, 0], balls[:, 0, 1]
    outside = (x < 0) | (x > TABLE.w) | (y < 0) | (y > TABLE.l)
    assert outside.mean() > 0.05  # in a pocket mouth, beyond the nose lines
    assert (act[:, 2] >= 60).all() and (act[:, 2] <= 89.9).all()
    assert (act[:, 0] >= 5).all() and (act[:, 0] <= 10).all()
    assert (np.hypot(act[:, 3], act[:, 4]) <= DEFAULT.miscue_radius).all()
    assert 3 < on[:, 1:].sum(1).mean() < 5


@pytest.mark.parametrize("geometry", ["pooltool", "exact"])
def test_a_hundred_thousand_masse_shots_near_cushions_end_on_the_cloth(geometry):
    # Before the fix 250 of these (pooltool geometry; 306 for exact) ended off the cloth, 232
    # of them off the table. About 3 s each.
    params = DEFAULT.replace(cushion_geometry=geometry)
    *_, res = family_result(100_000, seed=2, params=params)
    assert_all_rest_on_the_cloth(res, params)


def test_level_and_low_cue_shots_near_cushions_end_on_the_cloth():
    # The same layouts with a level or slightly raised cue, any speed, any tip offset: the
    # fuzzer met two such shots in 1.2 million that ended inside a cushion (this sample is not
    # known to hold one; it guards the level cue the way the massé family guards the raised).
    for theta, v0 in (((0.0, 0.0), (0.5, 10.0)), ((0.0, 30.0), (1.0, 10.0))):
        balls, on, act = masse_near_cushions(
            25_000, np.random.default_rng(7), TABLE, DEFAULT.cushion_clearance, theta, v0
        )
        assert (act[:, 2] <= theta[1]).all()
        assert_all_rest_on_the_cloth(simulate_shots(balls, on, act), DEFAULT)


@pytest.mark.parametrize("geometry", ["pooltool", "exact"])
def test_no_traced_masse_shot_passes_into_a_cushion(geometry):
    # Before the fix 9 of these 400 went more than 1e-6 m into a cushion (with either geometry).
    params = DEFAULT.replace(cushion_geometry=geometry)
    balls, on, act = masse_near_cushions(
        400, np.random.default_rng(3), TABLE, params.cushion_clearance
    )
    for s in range(0, len(balls), 100):  # 100 traced shots at a time: ~30 MB
        sl = slice(s, s + 100)
        res = simulate_shots(balls[sl], on[sl], act[sl], params=params, trace=True, trace_len=480)
        assert not res.trace.overflow.any()
        depth = cushion_penetration(res.trace, TABLE, params)
        assert depth.max() <= PENETRATION_TOL, (s + int(np.argmax(depth)), depth.max())


@pytest.mark.parametrize("name", REGRESSIONS)
def test_regression_shots_stay_out_of_the_cushions(name):
    # Each file's "bug" says what the shot did before; it must now rest on the cloth without
    # passing into a cushion on the way.
    case = json.loads((DATA_DIR / name).read_text())
    b, on, act = shot_arrays(case["balls"], case["action"])
    res = simulate_shots(b, on, act, trace=True, trace_len=2048)
    assert_all_rest_on_the_cloth(res, DEFAULT)
    assert not res.trace.overflow.any()
    assert cushion_penetration(res.trace, TABLE, DEFAULT)[0] <= PENETRATION_TOL


@pytest.mark.parametrize("geometry", ["pooltool", "exact"])
def test_every_layout_the_simulator_leaves_passes_the_validator(
    geometry, random_batch, breaks_batch
):
    # Random shots, breaks and massé shots near the cushions: the final positions, shot again,
    # are valid input (with the cue ball put back on the head spot after a scratch).
    params = DEFAULT.replace(cushion_geometry=geometry)
    t = TABLE
    rng = np.random.default_rng(5)
    batches = [random_batch, breaks_batch]
    batches.append(masse_near_cushions(3000, rng, t, params.cushion_clearance))
    for balls, on, act in batches:
        res = simulate_shots(balls, on, act, params=params)
        xy, left = res.final_xy.copy(), res.on_table.copy()
        scratch = ~left[:, 0]
        d = np.linalg.norm(xy - t.head_spot, axis=-1)
        free = ~((d < 2 * R) & left).any(1)
        xy[scratch, 0] = t.head_spot
        left[scratch, 0] = True
        keep = ~scratch | free
        assert keep.mean() > 0.9
        validate(xy[keep], left[keep], act[keep], t, params)


def _trace_of(states, times):
    """A one-shot trace from ball states [K, 10, 8] after events at ``times`` [K]."""
    k = len(times)
    return Trace(
        times=np.asarray(times, float)[None],
        states=np.asarray(states, float)[None],
        events=np.zeros((1, k, 3), np.int32),
        length=np.array([k]),
        overflow=np.array([False]),
    )


@pytest.mark.parametrize(
    "kind, y0, v, depth",
    [
        # Rolling straight through the bottom rail and off the table.
        ("rolling", 0.5, (0.0, -1.0), 1.0),
        # Rolling along it 3 um too deep.
        ("rolling", R - 3e-6, (0.3, 0.0), 3e-6),
        # Rolling into it and stopping 1 um inside contact (after v^2 / (2 u_r g)).
        ("rolling", R - 1e-6 + 0.02**2 / (2 * UR * G), (0.0, -0.02), 1e-6),
        # Sliding with its slip straight down, so friction pushes it up at u_s g: it dips 2 um
        # into the rail between two samples, vy^2 / (2 u_s g) below its start, and leaves.
        ("sliding", R - 2e-6 + 0.1**2 / (2 * US * G), (0.5, -0.1), 2e-6),
    ],
)
def test_the_penetration_check_finds_what_it_should(kind, y0, v, depth):
    # The check itself, on hand-made paths of the cue ball from (0.6, y0) at velocity v.
    vx, vy = v
    st = np.zeros((2, 10, 8))
    st[:, :, 7] = L.STATIONARY
    st[:, :, :2] = [[0.3 + 0.1 * i, 1.0] for i in range(10)]
    if kind == "rolling":
        st[0, 0] = [0.6, y0, vx, vy, -vy / R, vx / R, 0.0, L.ROLLING]
        t_end = np.hypot(vx, vy) / (UR * G)
    else:
        slip = 1.0  # u = v + R k x w = (0, -1) m/s
        st[0, 0] = [0.6, y0, vx, vy, (-slip - vy) / R, vx / R, 0.0, L.SLIDING]
        t_end = 2 * slip / (7 * US * G)
    found = cushion_penetration(_trace_of(st, [0.0, t_end]), TABLE, DEFAULT)[0]
    assert found == pytest.approx(depth, rel=0.05)
