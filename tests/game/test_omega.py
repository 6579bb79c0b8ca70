"""Macro actions: ghost-ball geometry, blocking, banks, and pots verified by simulation."""

import pickle

import numpy as np
import pytest

from ninepool_ti import make_table, simulate_shots
from ninepool_ti.game.omega import (
    MacroSet,
    difficulties,
    macros,
    macros_batch,
    natural_speed,
    phis,
)
from ninepool_ti.game.omega.geometry import BANK_E, _bank_point
from ninepool_ti.game.racks import random_layouts
from ninepool_ti.physics import runtime

R = 0.028575
T = make_table("9ft")


def _state(**pos):
    balls = np.zeros((10, 2))
    on = np.zeros(10, bool)
    for k, xy in pos.items():
        i = 0 if k == "cue" else int(k[1:])
        balls[i] = xy
        on[i] = True
    return balls, on


def test_straight_in_direct_macro_aims_at_the_ghost_ball():
    pocket = T.pockets[5, :2]  # rt
    obj = np.array([0.9, 2.0])
    u = (pocket - obj) / np.linalg.norm(pocket - obj)
    cue = obj - 0.6 * u
    balls, on = _state(cue=cue, b1=obj)
    om = macros(balls, on, T)
    m = [m for m in om if m.kind == "direct" and m.pocket == 5][0]
    assert m.cut == pytest.approx(0.0, abs=1e-6)
    assert m.phi == pytest.approx(np.degrees(np.arctan2(u[1], u[0])) % 360, abs=1e-9)
    assert m.d_cue == pytest.approx(0.6 - 2 * R, abs=1e-12)
    assert om[0] is m  # the easiest
    assert m.target == 1 and m.path[0] == pytest.approx(cue) and m.path[-1] == pytest.approx(pocket)


def test_a_ball_in_the_way_drops_the_path():
    pocket = T.pockets[5, :2]
    obj = np.array([0.9, 2.0])
    u = (pocket - obj) / np.linalg.norm(pocket - obj)
    cue = obj - 0.6 * u
    balls, on = _state(cue=cue, b1=obj, b5=obj - 0.3 * u + np.array([0.01, 0.0]))
    assert not [m for m in macros(balls, on, T) if m.kind == "direct" and m.pocket == 5]
    balls, on = _state(cue=cue, b1=obj, b5=obj + 0.12 * u)  # between the 1 and the pocket
    assert not [m for m in macros(balls, on, T) if m.kind == "direct" and m.pocket == 5]


def test_bank_point_makes_the_tangent_ratio_one_over_e():
    a = np.array([0.4, 1.0])
    t = np.array([0.9, 1.8])
    p = _bank_point(a, t, 0, R, BANK_E)  # the left rail line x = R
    assert p[0] == R
    tan_in = (p[1] - a[1]) / (a[0] - R)
    tan_out = (t[1] - p[1]) / (t[0] - R)
    assert tan_out == pytest.approx(tan_in / BANK_E)


def test_every_state_has_a_macro_even_when_all_is_blocked():
    rng = np.random.default_rng(5)
    b = random_layouts(200, rng)
    on = np.ones((200, 10), bool)
    om = macros_batch(b, on, T)
    assert all(len(o) >= 1 for o in om)
    assert any(o[0].kind == "safe" for o in om)
    # Batched and one-at-a-time agree.
    one = macros(b[7], on[7], T)
    assert [(m.kind, m.pocket, round(m.phi, 9)) for m in one] == [
        (m.kind, m.pocket, round(m.phi, 9)) for m in om[7]
    ]


def test_direct_macros_pot_the_ball_on_in_the_simulator(capsys):
    rng = np.random.default_rng(11)
    s = 400
    b = random_layouts(s, rng)
    on = np.ones((s, 10), bool)
    for k in range(s):
        on[k, rng.integers(2, 11) :] = False
    om = macros_batch(b, on, T)
    rows = [(k, m) for k in range(s) for m in om[k] if m.kind == "direct"]
    assert len(rows) > 150
    bb = np.stack([b[k] for k, _ in rows])
    oo = np.stack([on[k] for k, _ in rows])
    act = np.array([[natural_speed(m), m.phi, 0, 0, 0] for _, m in rows])
    res = simulate_shots(bb, oo, act)
    ok = [
        res.first_hit[i] == m.target and res.pocket[i, m.target] == m.pocket
        for i, (_, m) in enumerate(rows)
    ]
    rate = float(np.mean(ok))
    with capsys.disabled():
        print(f"\ndirect macros potted at natural speed: {rate:.1%} of {len(rows)}")
    assert rate > 0.8


def _signature(om):
    return [[(m.kind, m.pocket, m.target, m.via) for m in o] for o in om]


def _bits_as_numpy_only_on_the_cpu():
    """Ω(s)'s kernel matches numpy to the bit where Taichi's maths is the CPU's; on CUDA its
    acos and atan2 are NVIDIA's (libdevice), and the search takes numpy's Ω(s) there."""
    if runtime.current()["arch"] != "cpu":
        pytest.skip("the kernel's Ω(s) equals numpy's to the bit on the CPU only")


@pytest.mark.parametrize("kinds", [("direct", "bank", "kick", "combo"), ("direct", "combo")])
def test_the_kernel_gives_the_numpy_macros(kinds):
    # Random layouts with 1..9 object balls and some states with no ball on: the same macros,
    # in the same order, with the same aim, geometry and difficulty to the bit (a search must
    # not depend on which backend a process used), from both backends.
    _bits_as_numpy_only_on_the_cpu()
    rng = np.random.default_rng(21)
    s = 600
    b = random_layouts(s, rng)
    on = rng.random((s, 10)) < 0.6
    on[:, 0] = True
    on[:5, 1:] = False  # nothing to shoot at: no macro
    ref = macros_batch(b, on, T, kinds=kinds, max_per_state=8, backend="numpy")
    ker = macros_batch(b, on, T, kinds=kinds, max_per_state=8, backend="kernel")
    assert _signature(ker) == _signature(ref)
    pairs = [(m, n) for o, p in zip(ker, ref) for m, n in zip(o, p)]
    got = {m.kind for m, _ in pairs}
    assert got == set(kinds) | {"safe"}  # every kind asked for occurs, and the fallback
    for m, n in pairs:
        assert (m.phi, m.cut, m.d_cue, m.d_obj, m.difficulty) == (
            n.phi,
            n.cut,
            n.d_cue,
            n.d_obj,
            n.difficulty,
        )
        np.testing.assert_array_equal(m.path, n.path)
    assert all(o == [] for o in ker[:5])
    # Without a cap the lists are the same too (the kernel keeps every feasible candidate).
    full = macros_batch(b[:50], on[:50], T, kinds=kinds, backend="kernel")
    assert _signature(full) == _signature(
        macros_batch(b[:50], on[:50], T, kinds=kinds, backend="numpy")
    )


def test_the_serial_kernel_gives_the_parallel_one_s_macros():
    # Up to SERIAL_MAX_STATES states the kernel runs serialised: the same macros to the bit
    # as the same states inside a batch big enough to run in parallel, and as numpy.
    from ninepool_ti.game.omega.kernel import SERIAL_MAX_STATES

    runtime.init()
    most = runtime.serial_max(SERIAL_MAX_STATES, runtime.current())
    _bits_as_numpy_only_on_the_cpu()
    rng = np.random.default_rng(8)
    b = random_layouts(200, rng)
    on = rng.random((200, 10)) < 0.6
    on[:, 0] = True
    big = macros_batch(b, on, T, max_per_state=8, backend="kernel")
    for lo in range(0, 200, most):
        hi = lo + most
        small = macros_batch(b[lo:hi], on[lo:hi], T, max_per_state=8, backend="kernel")
        ref = macros_batch(b[lo:hi], on[lo:hi], T, max_per_state=8, backend="numpy")
        assert _signature(small) == _signature(big[lo:hi]) == _signature(ref)
        for o, p, q in zip(small, big[lo:hi], ref):
            assert [m.difficulty for m in o] == [m.difficulty for m in p]
            assert [m.phi for m in o] == [m.phi for m in q]


def test_lazy_macro_sets_are_the_eager_lists():
    # lazy=True (what the search asks for Omega(s')): per state a MacroSet whose difficulties
    # are read without building a Macro, and whose Macros, once read, are the eager ones.
    rng = np.random.default_rng(5)
    s = 300
    b = random_layouts(s, rng)
    on = rng.random((s, 10)) < 0.6
    on[:, 0] = True
    on[:3, 1:] = False
    eager = macros_batch(b, on, T, max_per_state=8, backend="kernel")
    lazy = macros_batch(b, on, T, max_per_state=8, backend="kernel", lazy=True)
    sets = [o for o in lazy if isinstance(o, MacroSet)]
    assert len(sets) > s // 2  # most states have a pot; the rest are safeties (plain lists)
    for o, e in zip(lazy, eager):
        assert len(o) == len(e)
        np.testing.assert_array_equal(difficulties(o), [m.difficulty for m in e])
        np.testing.assert_array_equal(phis(o), [m.phi for m in e])  # the aims, to the bit
    assert all(o._items is None for o in sets)  # nothing built so far
    assert _signature(lazy) == _signature(eager)
    for o, e in zip(lazy, eager):
        for m, n in zip(o, e):
            assert (m.kind, m.pocket, m.phi, m.cut, m.d_cue, m.d_obj, m.difficulty, m.target) == (
                n.kind,
                n.pocket,
                n.phi,
                n.cut,
                n.d_cue,
                n.d_obj,
                n.difficulty,
                n.target,
            )
            np.testing.assert_array_equal(m.path, n.path)
    o = sets[0]
    assert o[0] is o[0] and o[-1] is list(o)[-1] and o[:2] == list(o)[:2]  # built once
    with pytest.raises(ValueError):  # the batch's arrays are shared: read only
        difficulties(o)[0] = 0.0
    with pytest.raises(ValueError):
        phis(o)[0] = 0.0
    back = pickle.loads(pickle.dumps(sets[1]))  # a plain list, without the batch's columns
    assert type(back) is list and [m.name for m in back] == [m.name for m in sets[1]]
    assert len(pickle.dumps(sets[1])) < 2 * len(pickle.dumps(list(sets[1])))


def test_backend_is_checked():
    b, on = _state(cue=(0.5, 0.5), b1=(0.6, 1.5))
    with pytest.raises(ValueError, match="backend"):
        macros(b, on, T, backend="gpu")


def test_the_kernel_puts_cuts_at_the_limit_where_numpy_does():
    # A straight shot whose cut angle steps across the 80-degree limit by ~1e-12 degrees: the
    # kernel (which tests the limit with slack, then numpy's cut exactly) and numpy must agree
    # on every one, though Taichi's acos may round differently.
    P = T.pockets[5, :2]
    O = np.array([0.9, 2.0])
    u = (P - O) / np.linalg.norm(P - O)
    G = O - 2 * R * u
    rows = []
    for k in range(-40, 41):
        th = np.radians(80.0 + k * 1e-12)
        d = np.array([u[0] * np.cos(th) - u[1] * np.sin(th), u[0] * np.sin(th) + u[1] * np.cos(th)])
        b, on = _state(cue=G - 0.3 * d, b1=O)
        rows.append((b, on))
    b = np.stack([r[0] for r in rows])
    on = np.stack([r[1] for r in rows])
    ref = macros_batch(b, on, T, kinds=("direct",), backend="numpy")
    ker = macros_batch(b, on, T, kinds=("direct",), backend="kernel")
    assert _signature(ker) == _signature(ref)
    has_rt = [any(m.kind == "direct" and m.pocket == 5 for m in o) for o in ref]
    assert any(has_rt) and not all(has_rt)  # the sweep really crosses the limit


def test_max_per_state_is_checked():
    b, on = _state(cue=(0.5, 0.5), b1=(0.6, 1.5))
    for backend in ("numpy", "kernel"):
        with pytest.raises(ValueError, match="max_per_state"):
            macros(b, on, T, max_per_state=-1, backend=backend)


def test_positions_no_shot_can_start_from_are_refused_by_macros_and_the_root():
    """Omega(s) of a ball at NaN, balls far off the cloth, two balls in one place or no cue
    ball was a list of macros; the search's root took them too. Now each is one InputError
    naming the ball, and a table may be given by name."""
    from ninepool_ti import NineBall
    from ninepool_ti.errors import InputError

    b, on = _state(cue=(0.64, 0.5), b1=(0.5, 1.6))
    assert [m.name for m in macros(b, on, "9ft")] == [m.name for m in macros(b, on, T)]
    nan = b.copy()
    nan[1] = np.nan
    overlap = b.copy()
    overlap[1] = b[0] + [0.01, 0.0]
    no_cue = on.copy()
    no_cue[0] = False
    cases = [
        ((nan, on), "field 'balls.1': position must be finite"),
        ((b * 10, on), "field 'balls.cue': ball is off the playing area"),
        ((overlap, on), "balls cue and 1 overlap"),
        ((b, no_cue), "field 'balls.cue': the cue ball must be on the table"),
        ((b[:9], on), r"one state is balls \[10, 2\]"),
    ]
    game = NineBall(noise=None)
    for (balls, on_table), message in cases:
        with pytest.raises(InputError, match=message) as e:
            macros(balls, on_table, T)
        assert "shot" not in str(e.value)
        with pytest.raises(InputError, match=message.replace("one state", "a root")):
            game.root(balls, on_table)
    with pytest.raises(InputError, match="table must be a Table"):
        macros(b, on, 3)
    with pytest.raises(InputError, match="unknown table"):
        macros(b, on, "6ft")
