import json
from pathlib import Path

import numpy as np
import pytest

from ninepool_ti import InputError, make_table
from ninepool_ti.game.racks import rack_nine
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.table import PLACE_OK

R = 0.028575
DATA = Path(__file__).parents[1] / "data"
REGRESSIONS = (
    "regression_cue_placed_behind_pocket.json",
    "regression_cue_placed_behind_throat.json",
)


def test_seven_foot_table_keeps_the_pocket_cuts():
    t9, t7 = make_table("9ft"), make_table("7ft")
    assert t7.w == pytest.approx(0.9906) and t7.l == pytest.approx(1.9812)
    # Corner pocket rt sits at the same offset from its corner on both tables.
    assert t7.pockets[5, :2] - [t7.w, t7.l] == pytest.approx(t9.pockets[5, :2] - [t9.w, t9.l])
    assert t7.pockets[3, 1] == pytest.approx(t7.l / 2)
    with pytest.raises(InputError):
        make_table("12ft")


def test_on_cloth():
    t = make_table("9ft")
    pts = np.array([[0.5, 0.5], [R, 0.5], [R * 0.9, 0.5], [-0.01, 1.0], [0.6, 2.6], [0.635, 1.27]])
    assert list(t.on_cloth(pts, R)) == [True, True, False, False, False, True]


def test_rack_is_frozen_with_one_on_the_foot_spot_and_nine_in_the_middle():
    t = make_table("9ft")
    rack = rack_nine(np.random.default_rng(0))
    assert rack[1] == pytest.approx(t.foot_spot)
    centre = rack[1:].mean(0)
    assert rack[9] == pytest.approx(centre)
    d = np.linalg.norm(rack[1:, None] - rack[None, 1:], axis=-1)
    near = d[(d > 0) & (d < 2 * R + 1e-4)]
    assert len(near) == 2 * 16 and np.allclose(near, 2 * R + 2e-6)


def test_kernel_env_is_the_head_then_the_table_built_once_per_key():
    from ninepool_ti.physics.params import PhysicsParams

    t = make_table("7ft")
    env = t.kernel_env((1.0, 2.0))
    n_lin, n_jaw = len(t.linear), len(t.jaws)
    assert env[:4].tolist() == [1.0, 2.0, n_lin, n_jaw]
    np.testing.assert_array_equal(env[4 : 4 + 4 * n_lin], t.linear.ravel())
    pk = 4 + 4 * n_lin + 3 * n_jaw
    np.testing.assert_array_equal(env[pk : pk + 18], t.pockets.ravel())
    np.testing.assert_array_equal(env[pk + 18 : pk + 18 + n_lin], t.nose_sides)
    # Then each nose's unit direction and length, the kernel reads instead of working them out.
    fr = env[pk + 18 + n_lin :].reshape(n_lin, 3)
    np.testing.assert_array_equal(fr, t.nose_frames())
    d = t.linear[:, 2:] - t.linear[:, :2]
    np.testing.assert_allclose(fr[:, 2], np.hypot(d[:, 0], d[:, 1]), rtol=1e-15)
    np.testing.assert_allclose(fr[:, :2] * fr[:, 2:], d, rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(np.hypot(fr[:, 0], fr[:, 1]), 1.0, rtol=1e-15)
    # In single precision the whole vector is, the frames worked out in float32 arithmetic (as
    # an f32 kernel would from its float32 noses), not rounded from the float64 ones.
    e32 = t.kernel_env((1.0, 2.0), dtype=np.float32)
    assert e32.dtype == np.float32 and len(e32) == len(env)
    np.testing.assert_array_equal(e32[: pk + 18 + n_lin], env[: pk + 18 + n_lin].astype(np.float32))
    np.testing.assert_array_equal(e32[pk + 18 + n_lin :], t.nose_frames(np.float32).ravel())
    assert t.kernel_env((1.0, 2.0), dtype=np.float32) is e32
    assert np.any(t.nose_frames(np.float32) != t.nose_frames().astype(np.float32))
    assert t.kernel_env((1.0, 2.0)) is env  # cached on the table
    assert t.kernel_env((1.0, 3.0))[1] == 3.0
    other = PhysicsParams(max_events=7)
    a = t.kernel_env(DEFAULT.pack, key=("physics", DEFAULT))
    b = t.kernel_env(other.pack, key=("physics", other))
    assert a[:24].tolist() == DEFAULT.pack().tolist() and b[:24].tolist() == other.pack().tolist()
    # The preset is made once per process, with read-only arrays; another Table object has
    # a cache of its own.
    assert make_table("7ft") is t and not t.linear.flags.writeable
    import dataclasses

    other_table = dataclasses.replace(t, linear=t.linear.copy())
    assert other_table.kernel_env((1.0, 2.0)) is not env
    np.testing.assert_array_equal(other_table.kernel_env((1.0, 2.0)), env)


def test_kernel_env_needs_a_key_for_a_callable_head():
    table = make_table("9ft")
    with pytest.raises(TypeError, match="key"):
        table.kernel_env(lambda: [1.0, 2.0])
    env = table.kernel_env(lambda: [1.0, 2.0], key="k")
    assert env[:2].tolist() == [1.0, 2.0] and table.kernel_env(lambda: [9.0], key="k") is env


# ----- the playing area ------------------------------------------------------------------
CLEARANCES = {
    "pooltool": DEFAULT.cushion_clearance,
    "exact": DEFAULT.replace(cushion_geometry="exact").cushion_clearance,
}


@pytest.mark.parametrize("name", ["9ft", "7ft"])
@pytest.mark.parametrize("geometry", ["pooltool", "exact"])
def test_the_playing_area_is_the_cloth_a_ball_can_reach_from_the_middle(name, geometry):
    # The definition, by a flood fill on a 2.5 mm grid: a ball centre may go wherever it keeps the
    # contact distance from every nose and jaw and stays out of the pocket circles; what it can
    # reach from the middle of the table is where it can rest. Table.placement must agree away
    # from the boundaries (two cells either side are not judged).
    from scipy import ndimage

    t, c, h = make_table(name), CLEARANCES[geometry], 0.0025
    lo, hi = t.outline.min(0) - 0.05, t.outline.max(0) + 0.05
    gx, gy = np.arange(lo[0], hi[0], h), np.arange(lo[1], hi[1], h)
    xy = np.stack(np.meshgrid(gx, gy, indexing="ij"), -1)
    x, y = xy[..., 0], xy[..., 1]
    # Deep inside the nose rectangle everything is free: compute the rim only.
    rim = np.minimum.reduce([x, t.w - x, y, t.l - y]) < 0.15
    gap = np.full(x.shape, 1.0)
    dpk = np.full(x.shape, 1.0)
    gap[rim] = t.clearance(xy[rim]) - c
    d = np.linalg.norm(xy[rim][:, None] - t.pockets[:, :2], axis=-1) - t.pockets[:, 2]
    dpk[rim] = d.min(-1)
    free = (gap >= 0) & (dpk >= 0)
    labels, _ = ndimage.label(free)
    reach = labels == labels[len(gx) // 2, len(gy) // 2]
    judged = (np.abs(gap) > 2 * h) & (np.abs(dpk) > 2 * h)
    ok = t.placement(xy, c) == PLACE_OK
    assert (ok[judged] == reach[judged]).all()
    # The mouths count: some of the reachable cloth lies beyond the nose lines.
    beyond = (x < 0) | (x > t.w) | (y < 0) | (y > t.l)
    assert (reach & beyond & judged).sum() > 20


@pytest.mark.parametrize("name", ["9ft", "7ft"])
def test_every_nose_faces_the_cloth_on_its_side(name):
    t = make_table(name)
    p1, d = t.linear[:, :2], t.linear[:, 2:] - t.linear[:, :2]
    left = np.stack([-d[:, 1], d[:, 0]], 1) / np.hypot(*d.T)[:, None]
    mid = p1 + 0.5 * d
    cloth = t.nose_sides[:, None] * left
    assert t.inside_outline(mid + 2e-3 * cloth).all()
    assert not t.inside_outline(mid - 2e-3 * cloth).any()


TW, TL = 1.27, 2.54


@pytest.mark.parametrize(
    "xy, message",
    [
        ((-0.15, TL / 2), "off the playing area"),  # 15 cm behind the side pocket lc
        ((TW + 0.15, TL / 2), "off the playing area"),  # and rc
        ((-0.1, -0.1), "off the playing area"),  # behind the corner pocket lb
        ((TW + 0.09, TL + 0.02), "off the playing area"),  # beside the corner pocket rt
        ((-0.03, 1.1), "off the playing area"),  # behind the left rail by the side pocket
        ((0.5, -0.2), "off the playing area"),
        ((1e308, 0.5), "off the playing area"),
        ((0.01, 0.5), "inside a cushion"),
        ((-0.02, TL / 2), "over a pocket"),
        ((0.005, 0.005), "over a pocket"),  # in the corner, over lb's circle
    ],
)
def test_the_validator_rejects_a_ball_where_it_cannot_rest(xy, message):
    from ninepool_ti.physics.shots import validate

    t = make_table("9ft")
    balls = np.zeros((3, 10, 2))
    on = np.zeros((3, 10), bool)
    on[:, 0] = on[:, 4] = True
    balls[:, 0] = (0.6, 0.6)
    balls[:, 4] = (0.3, 0.3)
    balls[2, 4] = xy
    act = np.tile([2.0, 0.0, 0.0, 0.0, 0.0], (3, 1))
    with pytest.raises(InputError) as err:
        validate(balls, on, act, t, DEFAULT, ids=["a", "b", "c"])
    text = str(err.value)
    assert message in text and "shot 'c'" in text and "'balls.4'" in text and "\n" not in text


@pytest.mark.parametrize(
    "xy",
    [
        (0.0214, 2.487),  # in lt's mouth, inside the left rail's line
        (-0.003, TL / 2),  # in lc's mouth, beyond the rail line, short of the pocket circle
        (0.03, -0.005),  # in lb's mouth, beyond the bottom rail's line
        (R, 0.5),  # frozen on the left rail
    ],
)
def test_the_validator_accepts_a_ball_in_a_pocket_mouth_short_of_the_pocket(xy):
    from ninepool_ti.physics.shots import validate

    t = make_table("9ft")
    balls = np.zeros((1, 10, 2))
    on = np.zeros((1, 10), bool)
    on[0, 0] = True
    balls[0, 0] = xy
    assert t.placement(np.array(xy), R) == PLACE_OK
    validate(balls, on, np.array([[2.0, 0.0, 0.0, 0.0, 0.0]]), t, DEFAULT)


def test_the_ground_behind_a_pocket_or_a_throat_is_not_cloth():
    """Regressions (tests/data/regression_cue_placed_behind_*.json): beyond the noses, the
    ground behind a pocket, or behind the wall of a pocket's throat, is outside the table but
    clear of every cushion, and was taken for a pocket's mouth; ball in hand put the cue ball
    there, and the next shot sent it 50 m away. A mouth lies on the table's side of its pocket
    and in sight of its opening."""
    t = make_table("9ft")
    c, r = t.pockets[:, :2], t.pockets[:, 2:]
    inward = np.clip(c, 0.0, [t.w, t.l]) - c
    inward /= np.linalg.norm(inward, axis=1, keepdims=True)
    assert not t.on_cloth(c - (r + R) * inward, R).any()  # behind each pocket
    for name in REGRESSIONS:
        doc = json.loads((DATA / name).read_text())
        assert not t.on_cloth(np.array([doc["old_placement"]]), R)[0], name
    # In a side pocket's throat, beyond the nose line: a mouth.
    assert t.on_cloth(np.array([[-0.002, 1.27]]), R)[0]


def _mouth_points(t, step=0.004):
    """Points beyond the nose lines that on_cloth accepts (a grid)."""
    xs, ys = np.arange(-0.1, t.w + 0.1, step), np.arange(-0.1, t.l + 0.1, step)
    p = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)
    out = (p[:, 0] < 0) | (p[:, 0] > t.w) | (p[:, 1] < 0) | (p[:, 1] > t.l)
    p = p[out]
    return p[t.on_cloth(p, R)]


@pytest.mark.parametrize("name", ["9ft", "7ft"])
def test_a_ball_in_a_mouth_is_still_on_the_table(name):
    """Every point beyond the noses that on_cloth accepts is reached from the table: a ball
    there, rolled gently towards the middle of the table, drops or comes back onto the cloth
    (behind a wall or a pocket it would leave the table)."""
    from ninepool_ti import simulate_shots

    t = make_table(name)
    p = _mouth_points(t)
    assert len(p) > 50  # each pocket has a mouth
    mid = np.array([t.w / 2, t.l / 2])
    n = len(p)
    balls = np.zeros((n, 10, 2))
    balls[:, 0] = p
    on = np.zeros((n, 10), bool)
    on[:, 0] = True
    d = mid - p
    act = np.zeros((n, 5))
    act[:, 0] = 1.0
    act[:, 1] = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    res = simulate_shots(balls, on, act, table=t)
    up = res.on_table[:, 0]
    inside = t.on_cloth(res.final_xy[up, 0], R, tol=1e-7)
    assert inside.all(), p[up][~inside]


def test_ball_in_hand_after_the_regression_breaks_stays_on_the_table():
    from ninepool_ti.agents.base import Agent
    from ninepool_ti.game import GameState
    from ninepool_ti.physics.table import BALL_IDS

    for name in REGRESSIONS:
        doc = json.loads((DATA / name).read_text())
        t = make_table(doc["table"])
        balls, on = np.zeros((10, 2)), np.zeros(10, bool)
        for k, xy in doc["balls"].items():
            balls[BALL_IDS.index(k)], on[BALL_IDS.index(k)] = xy, True
        state = GameState(balls, on, is_break=False, ball_in_hand=True)
        xy = Agent().place(state, t, None)
        assert t.on_cloth(xy[None], R)[0] and 0 <= xy[0] <= t.w and 0 <= xy[1] <= t.l, name
