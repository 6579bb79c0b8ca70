"""Omega(s) candidates in one Taichi kernel: the geometry and clearance tests of
``omega.geometry.macros_batch`` for every (state, candidate) pair in parallel. It returns which
candidates are feasible and their path points; the host derives cut, distances and difficulty
from those points with the numpy code's own functions, so both backends agree to the bit.

The search builds Omega(s') for every legal-pot outcome of every batch of trials, so this is a
hot path (figures in docs/search.md). This kernel does the same arithmetic, candidate for
candidate, so ``omega.geometry.macros_batch`` gives the same macros whichever path it takes
(tests/game/test_omega.py compares the two on random layouts). One thread per (state,
candidate); candidates are laid out as in the numpy code:

    0..5     direct, pocket c
    6..29    bank, rail (c - 6) // 6, pocket (c - 6) % 6
    30..53   kick, rail (c - 30) // 6, pocket (c - 30) % 6
    54..107  combo, partner ball 1 + (c - 54) // 6, pocket (c - 54) % 6

Rails are (x = R), (x = w - R), (y = R), (y = l - R) for a ball centre. Each candidate lists up
to three path segments that must pass every other ball by 2R and up to two that must keep R
from the cushions (sampled at 11 points, as in numpy), then one shared loop tests them: one
call site per test keeps the inlined kernel small (docs/physics.md, "Taichi").
"""

import math

import taichi as ti

N_CAND = 108
# Cut limits are tested here with this slack (degrees) and again, exactly, on the host with
# numpy's arccos: Taichi's acos may differ from numpy's in the last bit, and a cut that close
# to a limit must fall on the side numpy puts it.
CUT_SLACK = 1e-6

N_PATH = 6  # most points in a candidate's path (a combination)
# Up to this many states the kernel runs serialised on the CPU (12 where Taichi's workers are
# not pinned, runtime.serial_max): below it a parallel launch's overhead outweighs the work
# (the break-even measured in docs/search.md: 7 states on 2 pinned threads).
SERIAL_MAX_STATES = 7
# Kind codes of the candidate blocks (index into omega.macro.KINDS).
DIRECT, BANK, KICK, COMBO = 0, 1, 2, 3
# Launch cost grows with the number of ndarray arguments (11-27 us each here, docs/physics.md,
# against a few us of work per state), so the kernel takes three packed arrays.
# inp [S, I_SIZE]: ball centres (x0, y0, x1, y1, ...), on-table flags, the ball on (-1: none).
I_BALLS, I_ON, I_TARGET, I_SIZE = 0, 20, 30, 31
# env: constants, cut limits, wanted kinds (1/0 for direct, bank, kick, combo), cushion
# counts, then the table: n_lin noses (x1, y1, x2, y2), n_jaw jaws (x, y, r), 6 pockets.
E_R, E_W, E_L, E_BANK_E = 0, 1, 2, 3
E_CUT = 4  # 4 cut limits (deg): direct and bank, kick, combination first and second cut
E_KINDS, E_NLIN, E_NJAW, E_DATA = 8, 12, 13, 14
# out [S, 108, O_SIZE]: feasible (1/0), then the path points x0, y0 .. x5, y5.
O_OK, O_PATH, O_SIZE = 0, 1, 13


@ti.func
def _norm(v):
    return ti.sqrt(v[0] * v[0] + v[1] * v[1])


@ti.func
def _unit(v):
    return v / ti.max(_norm(v), 1e-15)


@ti.func
def _cut(a, o):
    c = ti.min(ti.max(_unit(a).dot(_unit(o)), -1.0), 1.0)
    return ti.acos(c) * (180.0 / math.pi)


@ti.func
def _bank_point(a, t, axis, value, e, w, l):
    """(point, ok): where a ball from a meets the rail line to rebound to t, and whether that
    point lies on a cushion (not near a pocket mouth); as
    omega.geometry._bank_point and _on_rail."""
    other = 1 - axis
    ha = ti.abs(a[axis] - value)
    ht = ti.abs(t[axis] - value)
    valid = ha > 1e-6 and ht > 1e-6
    frac = 1.0 / (1.0 + ht / (e * (ha if valid else 1.0)))
    p = ti.Vector([0.0, 0.0], dt=ti.f64)
    p[axis] = value
    p[other] = a[other] + (t[other] - a[other]) * frac
    coord = p[other]
    hi = l if other == 1 else w
    ok = valid and coord > 0.12 and coord < hi - 0.12
    if other == 1:  # long rails: avoid the side pockets
        ok = ok and ti.abs(coord - l / 2.0) > 0.1
    if not valid:
        p = ti.Vector([0.0, 0.0], dt=ti.f64)  # numpy's nan_to_num
    return p, ok


@ti.func
def _seg_dist(p, a, b):
    d = b - a
    dd = ti.max(d.dot(d), 1e-18)
    t = ti.min(ti.max((p - a).dot(d) / dd, 0.0), 1.0)
    return _norm(p - (a + t * d))


@ti.func
def _touches_cushion(p, env: ti.template(), R):
    """A ball centred at p comes nearer than R to a cushion nose or jaw (less 1e-9 m). A nose
    or jaw whose box, grown by R, does not hold p is skipped: it is farther than R."""
    nlin = ti.cast(env[E_NLIN], ti.i32)
    njaw = ti.cast(env[E_NJAW], ti.i32)
    hit = False
    for i in range(nlin):
        o = E_DATA + 4 * i
        x1, y1, x2, y2 = env[o], env[o + 1], env[o + 2], env[o + 3]
        if (
            not hit
            and p[0] >= ti.min(x1, x2) - R
            and p[0] <= ti.max(x1, x2) + R
            and p[1] >= ti.min(y1, y2) - R
            and p[1] <= ti.max(y1, y2) + R
        ):
            p1 = ti.Vector([x1, y1], dt=ti.f64)
            d = ti.Vector([x2, y2], dt=ti.f64) - p1
            s = ti.min(ti.max((p - p1).dot(d) / d.dot(d), 0.0), 1.0)
            if _norm(p - (p1 + s * d)) < R - 1e-9:
                hit = True
    for j in range(njaw):
        o = E_DATA + 4 * nlin + 3 * j
        c = ti.Vector([env[o], env[o + 1]], dt=ti.f64)
        reach = env[o + 2] + R
        if not hit and ti.abs(p[0] - c[0]) <= reach and ti.abs(p[1] - c[1]) <= reach:
            if _norm(p - c) - env[o + 2] < R - 1e-9:
                hit = True
    return hit


@ti.func
def _ball(inp: ti.template(), s, j):
    return ti.Vector([inp[s, I_BALLS + 2 * j], inp[s, I_BALLS + 2 * j + 1]], dt=ti.f64)


@ti.kernel
def omega_kernel(
    inp: ti.types.ndarray(),  # [S, I_SIZE] f64 states (layout above)
    env: ti.types.ndarray(),  # [E_DATA + ...] f64 constants and table (layout above)
    out: ti.types.ndarray(),  # [S, 108, O_SIZE] f64 out: feasible, path points
    serial: ti.template(),  # run on the calling thread (see SERIAL_MAX_STATES)
):
    ti.loop_config(serialize=serial)
    for s, c in ti.ndrange(inp.shape[0], N_CAND):
        R = env[E_R]
        w = env[E_W]
        l = env[E_L]
        e = env[E_BANK_E]
        max_cut = env[E_CUT]
        pko = E_DATA + 4 * ti.cast(env[E_NLIN], ti.i32) + 3 * ti.cast(env[E_NJAW], ti.i32)
        tb = ti.cast(inp[s, I_TARGET], ti.i32)
        kind = DIRECT
        blk = c
        if c >= 54:
            kind = COMBO
            blk = c - 54
        elif c >= 30:
            kind = KICK
            blk = c - 30
        elif c >= 6:
            kind = BANK
            blk = c - 6
        good = tb >= 0 and env[E_KINDS + kind] > 0.5
        p = blk % 6
        grp = blk // 6  # rail (bank, kick) or partner - 1 (combo)
        tbi = ti.max(tb, 1)
        C = _ball(inp, s, 0)
        O = _ball(inp, s, tbi)
        P = ti.Vector([env[pko + 3 * p], env[pko + 3 * p + 1]], dt=ti.f64)
        G = O - 2.0 * R * _unit(P - O)  # direct ghost ball
        axis = grp // 2
        value = R if grp % 2 == 0 else (w - R if axis == 0 else l - R)
        zero = ti.Vector([0.0, 0.0], dt=ti.f64)
        # Path points, ball-clearance segments (point indices, extra ball skipped) and
        # cushion-clearance segments.
        q0, q1, q2, q3, q4, q5 = C, zero, zero, zero, zero, zero
        npts = 4
        b0a, b0b, b1a, b1b, b2a, b2b = C, zero, zero, zero, zero, zero
        nb = 3
        skipx = -1  # ball also skipped on segments 1 and 2 (combo partner)
        c0a, c0b, c1a, c1b = zero, zero, zero, zero
        nc = 1
        cut = 0.0
        if kind == DIRECT:
            cut = _cut(G - C, P - O)
            good = good and cut < max_cut + CUT_SLACK
            q1, q2, q3 = G, O, P
            b0b, b1a, b1b = G, O, P
            nb = 2
            c0a, c0b, c1a, c1b = O, P, C, G
            nc = 2
        elif kind == BANK:
            B, on_rail = _bank_point(O, P, axis, value, e, w, l)
            Gm = O - 2.0 * R * _unit(B - O)
            cut = _cut(Gm - C, B - O)
            good = good and cut < max_cut + CUT_SLACK and on_rail
            q1, q2, q3, q4 = Gm, O, B, P
            npts = 5
            b0b, b1a, b1b, b2a, b2b = Gm, O, B, B, P
            c0a, c0b = B, P
        elif kind == KICK:
            K, on_rail = _bank_point(C, G, axis, value, e, w, l)
            cut = _cut(G - K, P - O)  # as the cue ball arrives from the rail
            good = good and cut < env[E_CUT + 1] + CUT_SLACK and on_rail
            q1, q2, q3, q4 = K, G, O, P
            npts = 5
            b0b, b1a, b1b, b2a, b2b = K, K, G, O, P
            c0a, c0b = O, P
        else:
            x = grp + 1
            X = _ball(inp, s, x)
            GX = X - 2.0 * R * _unit(P - X)  # where the ball on must be when it hits X
            GA = O - 2.0 * R * _unit(GX - O)  # ghost for the cue ball
            cut = _cut(GA - C, GX - O)
            cut2 = _cut(GX - O, P - X)
            good = (
                good
                and inp[s, I_ON + x] > 0.5
                and tb != x
                and cut < env[E_CUT + 2] + CUT_SLACK
                and cut2 < env[E_CUT + 3] + CUT_SLACK
            )
            q1, q2, q3, q4, q5 = GA, O, GX, X, P
            npts = 6
            b0b, b1a, b1b, b2a, b2b = GA, O, GX, X, P
            skipx = x
            c0a, c0b = X, P
        # Ball clearance: each segment passes every ball on (but the cue ball, the ball on
        # and, after the first segment, a combination's partner) by 2R.
        for k in range(3):
            a = b0a
            b = b0b
            if k == 1:
                a, b = b1a, b1b
            elif k == 2:
                a, b = b2a, b2b
            if good and k < nb:
                for j in range(10):
                    skip = j == 0 or j == tb or (k > 0 and j == skipx)
                    if good and inp[s, I_ON + j] > 0.5 and not skip:
                        if _seg_dist(_ball(inp, s, j), a, b) < 2.0 * R - 1e-9:
                            good = False
        # Cushion clearance: 11 samples t = i / 11 along a -> b keep R from every nose and jaw.
        for k in range(2):
            a = c0a
            b = c0b
            if k == 1:
                a, b = c1a, c1b
            if good and k < nc:
                step = 1.0 / 11.0
                for i in range(11):
                    pt = a + (i * step) * (b - a)
                    inner = pt[0] >= R and pt[0] <= w - R and pt[1] >= R and pt[1] <= l - R
                    if good and not inner and _touches_cushion(pt, env, R):
                        good = False
        out[s, c, O_OK] = 1.0 if good else 0.0
        out[s, c, O_PATH + 0] = q0[0]
        out[s, c, O_PATH + 1] = q0[1]
        out[s, c, O_PATH + 2] = q1[0]
        out[s, c, O_PATH + 3] = q1[1]
        out[s, c, O_PATH + 4] = q2[0]
        out[s, c, O_PATH + 5] = q2[1]
        out[s, c, O_PATH + 6] = q3[0]
        out[s, c, O_PATH + 7] = q3[1]
        if npts > 4:
            out[s, c, O_PATH + 8] = q4[0]
            out[s, c, O_PATH + 9] = q4[1]
        if npts > 5:
            out[s, c, O_PATH + 10] = q5[0]
            out[s, c, O_PATH + 11] = q5[1]
