"""The Table I input planes (ninepool_ti.game.features)."""

import cv2
import numpy as np
import pytest

from ninepool_ti.errors import InputError
from ninepool_ti.game import features as F
from ninepool_ti.game.omega.geometry import macros, macros_batch, pocket_targets
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.table import make_table

R = DEFAULT.ball.R
TABLE = make_table("9ft")
ROWS, COLS = np.mgrid[: F.H, : F.W]


def centre(plane):
    """Mass centre (column, row) of a plane."""
    m = plane.sum()
    return np.array([(plane * COLS).sum() / m, (plane * ROWS).sum() / m])


def spread_layout(rng, n_on=10, gap=4.0):
    """[10, 2] centres with the first n_on balls at least 2R + ``gap`` pixels apart."""
    s = F.plane_grid(TABLE).scale
    pts = []
    while len(pts) < n_on:
        p = rng.uniform([2 * R, 2 * R], [TABLE.w - 2 * R, TABLE.l - 2 * R])
        if all(np.hypot(*(p - q)) > 2 * R + gap / s for q in pts):
            pts.append(p)
    out = np.zeros((10, 2))
    out[:n_on] = pts
    return out


def one(balls, on):
    return F.state_planes(np.asarray(balls)[None], np.asarray(on)[None], TABLE)[0]


def seg_dist(p, a, b):
    d = b - a
    t = np.clip(((p - a) @ d) / max(d @ d, 1e-12), 0, 1)
    return np.hypot(*(p - (a + t[:, None] * d)).T)


def poly_dist(pix, poly):
    """Distance (px) from points pix [n, 2] to the polyline poly [K, 2] (both in pixels)."""
    return np.min([seg_dist(pix, a, b) for a, b in zip(poly[:-1], poly[1:])], axis=0)


def lit(plane, thr):
    r, c = np.nonzero(plane > thr)
    return np.stack([c, r], 1).astype(float)


def test_shapes_dtype_range():
    rng = np.random.default_rng(0)
    balls = np.stack([spread_layout(rng) for _ in range(3)])
    on = np.ones((3, 10), bool)
    on[1, 4] = False
    sp = F.state_planes(balls, on, TABLE)
    assert len(F.PLANE_NAMES) == 10 and (F.H, F.W) == (125, 62)
    assert sp.shape == (3, 10, 125, 62) and sp.dtype == np.float32
    assert sp.min() >= 0.0 and sp.max() <= 1.0
    assert not sp[:, F.P_PATH].any()  # plane 6 belongs to the macro
    for p in (0, 1, 2, 3, 4, 5, 7, 8, 9):
        assert sp[:, p].max() > 0.5, F.PLANE_NAMES[p]
    mp = F.macro_planes([np.array([[0.2, 0.3], [1.0, 2.0]])], TABLE)
    assert mp.shape == (1, 125, 62) and mp.dtype == np.float32 and 0 <= mp.min() <= mp.max() <= 1


def test_map_orientation_and_area():
    g = F.plane_grid(TABLE)
    mid = g.to_pixels([TABLE.w / 2, TABLE.l / 2])
    np.testing.assert_allclose(mid, [(F.W - 1) / 2, (F.H - 1) / 2], atol=1e-9)
    foot, head = g.to_pixels([0.0, TABLE.l]), g.to_pixels([0.0, 0.0])
    assert 0 < foot[1] < 10 and F.H - 10 < head[1] < F.H  # foot rail at the top rows
    right = g.to_pixels([TABLE.w, 0.0])
    # One scale on both axes: the nose rectangle keeps the table's 1:2 shape.
    np.testing.assert_allclose((head[1] - foot[1]) / (right[0] - head[0]), TABLE.l / TABLE.w)
    # Every pocket target (the end of any aiming path) lies inside the planes.
    pk = g.to_pixels(pocket_targets(TABLE, R))
    assert (pk >= -0.5).all() and (pk[:, 0] <= F.W - 0.5).all() and (pk[:, 1] <= F.H - 0.5).all()
    assert g.r_px == pytest.approx(R * g.scale)


@pytest.mark.parametrize("xy", [(0.3, 0.4), (1.0, 2.2), (0.6371, 1.2733), (0.05, 2.49)])
def test_cue_plane_centre_at_cue_pixel(xy):
    balls = np.zeros((10, 2))
    balls[0] = xy
    balls[1] = (0.6, 1.9)
    on = np.zeros(10, bool)
    on[[0, 1]] = True
    p = one(balls, on)
    got = centre(p[F.P_CUE])
    want = F.to_pixels(np.array(xy), TABLE)
    assert np.abs(got - want).max() < 1.0
    # Anti-aliased area coverage: the plane holds the disc's area (pi r^2 pixels).
    assert p[F.P_CUE].sum() == pytest.approx(np.pi * F.plane_grid(TABLE).r_px ** 2, rel=0.05)


def test_ball_on_and_next_three_follow_the_lowest_balls():
    rng = np.random.default_rng(1)
    balls = spread_layout(rng)
    pix = F.to_pixels(balls, TABLE)
    on = np.ones(10, bool)
    p = one(balls, on)
    for plane, ball in zip((1, 2, 3, 4), (1, 2, 3, 4)):
        assert np.abs(centre(p[plane]) - pix[ball]).max() < 1.0
    on[1] = False  # the 1 is down: the 2 is on, then 3, 4, 5
    p = one(balls, on)
    for plane, ball in zip((1, 2, 3, 4), (2, 3, 4, 5)):
        assert np.abs(centre(p[plane]) - pix[ball]).max() < 1.0
    on[[3, 6]] = False
    p = one(balls, on)
    for plane, ball in zip((1, 2, 3, 4), (2, 4, 5, 7)):
        assert np.abs(centre(p[plane]) - pix[ball]).max() < 1.0


def test_next_planes_empty_when_fewer_balls_remain():
    rng = np.random.default_rng(2)
    balls = spread_layout(rng)
    pix = F.to_pixels(balls, TABLE)
    on = np.zeros(10, bool)
    on[[0, 7, 9]] = True
    p = one(balls, on)
    assert np.abs(centre(p[1]) - pix[7]).max() < 1.0
    assert np.abs(centre(p[2]) - pix[9]).max() < 1.0
    assert not p[3].any() and not p[4].any()
    on[7] = False
    p = one(balls, on)
    assert np.abs(centre(p[1]) - pix[9]).max() < 1.0
    assert not p[2:5].any()
    on[0] = False  # cue ball in hand: an empty cue plane
    assert not one(balls, on)[0].any()


@pytest.mark.parametrize("n_on", [10, 6, 2])
def test_all_balls_plane_has_one_blob_per_ball(n_on):
    rng = np.random.default_rng(10 + n_on)
    balls = spread_layout(rng, n_on=10)
    on = np.zeros(10, bool)
    on[rng.choice(10, n_on, replace=False)] = True
    p = one(balls, on)[F.P_ALL]
    n, labels = cv2.connectedComponents((p > 0).astype(np.uint8), connectivity=8)
    assert n - 1 == n_on
    # Each blob sits on one ball on the table.
    pix = F.to_pixels(balls[on], TABLE)
    for k in range(1, n):
        c = centre(p * (labels == k))
        assert np.hypot(*(pix - c).T).min() < 1.0


def test_path_plane_follows_the_macro_polyline():
    rng = np.random.default_rng(3)
    balls = spread_layout(rng)
    on = np.ones(10, bool)
    ms = macros(balls, on, TABLE)
    longest = max(ms, key=lambda m: len(m.path))
    assert len(longest.path) >= 3
    plane = F.macro_planes([longest], TABLE)[0]
    poly = F.to_pixels(longest.path, TABLE)
    # Lights pixels all along the polyline ...
    for a, b in zip(poly[:-1], poly[1:]):
        for t in np.linspace(0, 1, int(np.hypot(*(b - a)) * 2) + 2):
            q = a + t * (b - a)
            c, r = int(np.floor(q[0])), int(np.floor(q[1]))
            win = plane[max(r, 0) : r + 2, max(c, 0) : c + 2]
            assert win.max() > 0.3, (q, win)
    # ... and nothing far from it.
    assert poly_dist(lit(plane, 0.02), poly).max() < 2.0
    # A path given as an array draws the same.
    np.testing.assert_array_equal(F.macro_planes([longest.path], TABLE)[0], plane)


def test_nine_to_pocket_plane_has_six_lines():
    rng = np.random.default_rng(4)
    balls = spread_layout(rng)
    on = np.ones(10, bool)
    p = one(balls, on)[F.P_NINE]
    nine = F.to_pixels(balls[9], TABLE)
    ends = F.to_pixels(pocket_targets(TABLE, R), TABLE)
    pts = lit(p, 0.02)
    d = np.stack([seg_dist(pts, nine, e) for e in ends])  # [6, n]
    assert d.min(0).max() < 1.6  # every lit pixel is on one of the six lines
    for k, e in enumerate(ends):
        near_line = d[k] < 0.8
        assert near_line.sum() > 0.6 * np.hypot(*(e - nine))  # the whole line is drawn
        # It reaches the pocket: lit pixels within 1.5 px of its end.
        assert np.hypot(*(pts[near_line] - e).T).min() < 1.5
    on[9] = False
    assert not one(balls, on)[F.P_NINE].any()


def test_static_planes_drawn_once_and_shared():
    rng = np.random.default_rng(5)
    balls = np.stack([spread_layout(rng) for _ in range(4)])
    sp = F.state_planes(balls, np.ones((4, 10), bool), TABLE)
    st = F.static_planes(TABLE)
    for s in range(4):
        np.testing.assert_array_equal(sp[s, 8:], st)
    assert F.static_planes(make_table("9ft")) is st  # cached per table geometry
    small = F.static_planes(make_table("7ft"))
    assert not np.array_equal(small, st)
    # The cushion plane lights the foot rail's nose line; the pocket plane the pocket centres.
    g = F.plane_grid(TABLE)
    c, r = g.to_pixels([TABLE.w / 2, TABLE.l])
    assert st[0, int(round(r)) - 1 : int(round(r)) + 2, int(round(c))].max() > 0.4
    for c, r in g.to_pixels(TABLE.pockets[:, :2]):
        c = int(np.clip(round(c), 0, F.W - 1))
        assert st[1, int(round(r)), c] > 0.9
    assert not st[1, F.H // 2 - 20 : F.H // 2 - 10, F.W // 2].any()


@pytest.mark.parametrize("channels_last", [False, True])
def test_few_states_stamped_one_by_one_equal_the_batched_stamping(monkeypatch, channels_last):
    rng = np.random.default_rng(8)
    S = 5
    balls = np.stack([spread_layout(rng) for _ in range(S)])
    on = rng.random((S, 10)) < 0.7
    # Discs cut by every edge of the planes, and one wholly outside them.
    g = F.plane_grid(TABLE)
    at = lambda c, r: [g.x0 + (c + 0.5) / g.scale, g.y0 - (r + 0.5) / g.scale]  # noqa: E731
    balls[0, 1:5] = [at(-0.2, 40), at(F.W - 0.8, 50), at(30, -0.3), at(20, F.H - 0.7)]
    balls[1, 2] = [-1.0, -1.0]
    on[:2, 1:5] = True
    monkeypatch.setattr(F, "_STAMP_LOOP_MAX", S)
    each = F.state_planes(balls, on, TABLE, channels_last=channels_last)
    monkeypatch.setattr(F, "_STAMP_LOOP_MAX", 0)
    batched = F.state_planes(balls, on, TABLE, channels_last=channels_last)
    np.testing.assert_array_equal(each, batched)
    assert (
        each[0].sum() > 0
        and (each[:, ..., F.P_ALL] if channels_last else each[:, F.P_ALL]).max() == 1.0
    )


def test_batched_features_equal_per_pair_planes():
    rng = np.random.default_rng(6)
    balls = np.stack([spread_layout(rng) for _ in range(4)])
    on = np.ones((4, 10), bool)
    on[1, [1, 2, 3]] = False
    on[3, 1:8] = False
    ms = macros_batch(balls, on, TABLE)
    ms[2] = []  # a state without macros contributes no rows
    x, si = F.features(balls, on, ms, TABLE)
    counts = [len(m) for m in ms]
    assert x.shape == (sum(counts), 10, F.H, F.W) and x.dtype == np.float32
    np.testing.assert_array_equal(si, np.repeat(np.arange(4), counts))
    row = 0
    for s in range(4):
        ref = one(balls[s], on[s])
        for m in ms[s]:
            want = ref.copy()
            want[F.P_PATH] = F.macro_planes([m.path], TABLE)[0]
            np.testing.assert_array_equal(x[row], want)
            row += 1
    # Pairs of one state share its planes; different macros differ in plane 6 only.
    s0 = np.nonzero(si == 0)[0]
    assert len(s0) >= 2
    keep = [p for p in range(10) if p != F.P_PATH]
    np.testing.assert_array_equal(x[s0[0], keep], x[s0[1], keep])
    assert not np.array_equal(x[s0[0], F.P_PATH], x[s0[1], F.P_PATH])
    # Writing into a caller's buffer gives the same result.
    buf = np.zeros((len(si) + 3, 10, F.H, F.W), np.float32)
    x2, _ = F.features(balls, on, ms, TABLE, out=buf)
    np.testing.assert_array_equal(x2, x)
    assert np.shares_memory(x2, buf)


def test_channels_last_features_and_pair_planes_hold_the_same_inputs():
    rng = np.random.default_rng(7)
    balls = np.stack([spread_layout(rng) for _ in range(3)])
    on = np.ones((3, 10), bool)
    on[2, 1:6] = False
    ms = macros_batch(balls, on, TABLE)
    ms[1] = []
    x, si = F.features(balls, on, ms, TABLE)
    # The channels-last layout: the same values, seen through a [M, H, W, 10] array.
    xc, sic = F.features(balls, on, ms, TABLE, channels_last=True)
    np.testing.assert_array_equal(xc, x)
    np.testing.assert_array_equal(sic, si)
    assert xc.base is not None and xc.transpose(0, 2, 3, 1).flags.c_contiguous
    buf = np.zeros((len(si) + 2, F.H, F.W, 10), np.float32)
    xb, _ = F.features(balls, on, ms, TABLE, out=buf, channels_last=True)
    np.testing.assert_array_equal(xb, x)
    assert np.shares_memory(xb, buf)
    # One pair per state (a learner's batch): drawn straight into the rows, the same values.
    one = [m[:1] for m in ms]
    x1, _ = F.features(balls, on, one, TABLE)
    xb1, si1 = F.features(balls, on, one, TABLE, out=buf, channels_last=True)
    assert len(si1) == 2 and np.shares_memory(xb1, buf)
    np.testing.assert_array_equal(xb1, x1)
    np.testing.assert_array_equal(x1[0], x[0])
    with pytest.raises(InputError, match="C-contiguous float32"):
        F.features(
            balls,
            on,
            ms,
            TABLE,
            out=np.zeros((len(si), 10, F.H, F.W), np.float32),
            channels_last=True,
        )
    # pair_planes: each state once (the two with macros), each pair's path plane.
    planes, paths, rows, si2 = F.pair_planes(balls, on, ms, TABLE)
    assert planes.shape == (2, 10, F.H, F.W) and paths.shape == (len(si), F.H, F.W)
    np.testing.assert_array_equal(si2, si)
    assert not planes[:, F.P_PATH].any()
    rebuilt = planes[rows].copy()
    rebuilt[:, F.P_PATH] = paths
    np.testing.assert_array_equal(rebuilt, x)


def test_bad_inputs_raise_input_error():
    with pytest.raises(InputError):
        F.state_planes(np.zeros((10, 2)), np.ones(10, bool), TABLE)
    with pytest.raises(InputError):
        F.state_planes(np.zeros((2, 10, 2)), np.ones((3, 10), bool), TABLE)
    two = (np.full((2, 10, 2), 0.5), np.ones((2, 10), bool))
    for bad in (np.zeros((2, 10, F.H, F.W), np.float32), np.zeros((2, F.H, F.W, 10))):
        with pytest.raises(InputError, match="C-contiguous float32"):
            F.state_planes(*two, TABLE, channels_last=True, out=bad)
    with pytest.raises(InputError, match="one list per state"):
        F.pair_planes(*two, [[]], TABLE)
    with pytest.raises(InputError, match="one list per state"):
        F.features(np.full((2, 10, 2), 0.5), np.ones((2, 10), bool), [[]], TABLE)
    with pytest.raises(InputError):
        F.macro_planes([np.zeros((3, 3))], TABLE)


def test_feature_sheet_png(tmp_path):
    rng = np.random.default_rng(7)
    balls = spread_layout(rng)
    on = np.ones(10, bool)
    m = macros(balls, on, TABLE)[0]
    out = tmp_path / "sheet.png"
    img = F.feature_sheet(balls, on, m, TABLE, out)
    back = cv2.imread(str(out))
    h, w = F.sheet_size()
    assert back.shape == (h, w, 3) == img.shape
    assert h >= 2 * 3 * F.H and w >= 5 * 3 * F.W
    # The cue-ball panel (top left) shows a bright disc; the panels differ.
    panel = back[
        F.SHEET_TITLE + F.SHEET_PAD + F.SHEET_LABEL : F.SHEET_TITLE
        + F.SHEET_PAD
        + F.SHEET_LABEL
        + 3 * F.H,
        F.SHEET_PAD : F.SHEET_PAD + 3 * F.W,
    ]
    assert panel.max() > 200 and (panel > 100).mean() < 0.01
