"""Omega(s) in numpy, the reference: aiming paths for the ball on, batched over states.

Kinds (``omega.macro``):
  direct  ghost-ball aim at the ball on, straight into a pocket;
  bank    the ball on banks off one rail into the pocket (mirror-image aim);
  kick    the cue ball reaches the ghost ball off one rail;
  combo   the ball on sends a second ball into the pocket;
  safe    when nothing above is feasible: a full or thin hit on the ball on (still legal).
Paths that pass within 2R of another ball, or within R of a cushion, are dropped. Each macro
carries a difficulty: the inverse of the angular tolerance of phi (radians^-1) that still
pockets the ball, from ghost-ball geometry (cf. Dussault & Landry, "Optimization of a billiard
player -- tactical play", 2006), times a penalty per rail; lower is easier.
"""

from __future__ import annotations

import math

import numpy as np

from ninepool_ti.errors import InputError
from ninepool_ti.game.omega import kernel as K
from ninepool_ti.game.omega.macro import KERNEL_KINDS, Macro, MacroSet, _angle, _Columns
from ninepool_ti.game.rules import ball_on
from ninepool_ti.physics import (
    DEFAULT,
    PhysicsParams,
    Table,
    make_table,
    runtime,
    validate_positions,
)
from ninepool_ti.physics.params import CUSHION_GEOMETRIES
from ninepool_ti.physics.table import as_table

MAX_CUT_DEG = 80.0  # direct shots and banks
KICK_MAX_CUT_DEG = 70.0
COMBO_MAX_CUTS_DEG = (60.0, 45.0)  # a combination's cut on the ball on, and on the partner
BANK_PENALTY = 3.0
KICK_PENALTY = 4.0
COMBO_PENALTY = 4.0
SAFE_DIFFICULTY = 1.0e4
# Effective ratio of rebound to incoming normal speed for aiming banks and kicks (fitted
# against the simulator: e_c = 0.85 less the slide the cushion's friction starts).
BANK_E = 0.85


def _seg_dist(p, a, b):
    """Distance from points p [..., 2] to segments a-b [..., 2] (broadcast)."""
    d = b - a
    dd = np.maximum((d * d).sum(-1), 1e-18)
    t = np.clip(((p - a) * d).sum(-1) / dd, 0.0, 1.0)
    q = a + t[..., None] * d
    return np.linalg.norm(p - q, axis=-1)


def _balls_clear(a, b, balls, on, skip, R, mask):
    """``mask`` [S, K] and-ed with: segment a-b [S, K, 2] passes no ball (other than those
    ``skip`` [S, K, 10] allows) within 2R. Only candidates still in ``mask`` are measured.

    balls [S, 10, 2], on [S, 10].
    """
    si, ki = np.nonzero(mask)
    if len(si) == 0:
        return mask
    d = _seg_dist(balls[si], a[si, ki][:, None, :], b[si, ki][:, None, :])  # [n, 10]
    hit = (d < 2 * R - 1e-9) & on[si] & ~skip[si, ki]
    out = mask.copy()
    out[si, ki] = ~hit.any(-1)
    return out


def _cushion_clear(a, b, table, R, mask, n=12):
    """``mask`` [...] and-ed with: a ball centre moving a->b keeps R from every cushion nose
    and jaw. The last sample stops short of b (b may lie in a pocket mouth)."""
    ts = np.linspace(0.0, 1.0, n)[:-1]
    pts = a[..., None, :] + ts[:, None] * (b - a)[..., None, :]
    x, y = pts[..., 0], pts[..., 1]
    # Inside the rectangle shrunk by R nothing can touch a cushion: test only the rest.
    edge = ~((x >= R) & (x <= table.w - R) & (y >= R) & (y <= table.l - R))
    edge &= mask[..., None]
    out = mask.copy()
    if edge.any():
        bad = np.zeros(edge.shape, bool)
        bad[edge] = table.clearance(pts[edge]) < R - 1e-9
        out &= ~bad.any(-1)
    return out


def _unit(v, norm=None):
    """v [..., 2] over its length (``norm`` [...], when the caller has it already)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True) if norm is None else norm[..., None]
    return v / np.maximum(n, 1e-15)


def _cut(aim_dir, obj_dir):
    return _cut_of_units(_unit(aim_dir), _unit(obj_dir))


def _cut_of_units(a, o):
    """The cut angle (deg) between two unit vectors [..., 2]."""
    c = np.clip((a * o).sum(-1), -1.0, 1.0)
    return np.degrees(np.arccos(c))


def pocket_targets(table: Table, R: float) -> np.ndarray:
    """[6, 2] where the object ball's centre is sent: the pocket mouth, between the jaws."""
    tgt = table.pockets[:, :2].copy()
    return tgt


def _tolerance(table: Table, R: float) -> np.ndarray:
    """[6] half-width (m) of the opening the object ball centre may pass (mouth less R)."""
    return table.pockets[:, 2] - R * 0.5


def _difficulty(d_cue, d_obj, cut_deg, tol):
    # An aim error dphi moves the contact point by d_cue*dphi, turning the object ball by
    # about d_cue*dphi / (2R cos cut); it misses once d_obj times that exceeds the tolerance.
    R = DEFAULT.ball.R
    c = np.cos(np.radians(np.minimum(cut_deg, 89.0)))
    return d_cue * d_obj / (2 * R * tol * c) + d_obj / tol


def _rails(table: Table, R: float):
    """The four rail lines for a ball centre: (axis, value); axis 0: x = value, 1: y = value."""
    return [(0, R), (0, table.w - R), (1, R), (1, table.l - R)]


def _bank_point(a, t, axis, value, e):
    """Where a ball from ``a`` must meet the rail line (axis, value) to rebound to ``t``.

    The rebound keeps the tangential speed and returns e of the normal speed, so the outgoing
    tangent of the angle is 1/e times the incoming one (a mirror image when e = 1). NaN where
    a and t are not on the table side of the line."""
    other = 1 - axis
    ha = np.abs(a[..., axis] - value)
    ht = np.abs(t[..., axis] - value)
    valid = (ha > 1e-6) & (ht > 1e-6)
    frac = 1.0 / (1.0 + ht / (e * np.where(valid, ha, 1.0)))
    p = np.empty(np.broadcast(a, t).shape)
    p[..., axis] = value
    p[..., other] = a[..., other] + (t[..., other] - a[..., other]) * frac
    p[~valid] = np.nan
    return p


def _on_rail(p, axis, table, R):
    """The bounce point lies on a cushion (not in a pocket mouth)."""
    other = 1 - axis
    lo, hi = 0.0, (table.l if other == 1 else table.w)
    coord = p[..., other]
    ok = (coord > lo + 0.12) & (coord < hi - 0.12)
    if other == 1:  # long rails: avoid the side pockets
        ok &= np.abs(coord - table.l / 2) > 0.1
    return ok & np.isfinite(coord)


def macros_batch(
    balls,
    on_table,
    table: Table | None = None,
    R: float = DEFAULT.ball.R,
    kinds=("direct", "bank", "kick", "combo"),
    max_per_state: int | None = None,
    backend: str = "auto",
    lazy: bool = False,
):
    """Omega(s) for S states: a list (per state) of Macro lists, easiest first.

    balls [S, 10, 2], on_table [S, 10]. Every state with a ball on gets at least one macro.
    Candidates of a kind are laid along one axis K (pockets x rails, pockets x partner balls)
    so each kind costs a handful of numpy calls whatever the number of states.

    ``backend``: "numpy" (this function's own code, the reference), "kernel" (the same tests
    for every candidate in one Taichi launch, ``omega.kernel``; 2-4x the states/s) or "auto":
    the kernel where Taichi already runs on the CPU in f64 in this process (a process that
    simulates shots), numpy elsewhere (a learner need not start Taichi for Omega; on CUDA,
    where the bit-equality below has not been checked, fused multiply-adds could break it).
    On the CPU both give the same macros to the bit (tests/game/test_omega.py).

    ``lazy``: the kernel path returns each state's macros as a ``MacroSet``, a sequence that
    keeps them as arrays and builds the Macro objects only when one is read; ``difficulties``
    reads its difficulties without building any. For callers (the search) that value most
    states by their easiest macro and never look at the rest. The numpy path ignores it.
    """
    table = table or make_table("9ft")
    balls = np.asarray(balls, dtype=np.float64)
    on = np.asarray(on_table, dtype=bool)
    if backend not in ("auto", "numpy", "kernel"):
        raise ValueError(f"backend must be auto, numpy or kernel, not {backend!r}")
    if max_per_state is not None and max_per_state < 0:
        raise ValueError(f"max_per_state must be >= 0 or None, got {max_per_state}")
    if backend == "auto":
        now = runtime.current()
        backend = "kernel" if now["arch"] == "cpu" and now["fp"] == "f64" else "numpy"
    if backend == "kernel":
        return _macros_kernel(balls, on, table, R, kinds, max_per_state, lazy)
    S = balls.shape[0]
    tgt_ball = ball_on(on)
    has = tgt_ball >= 0
    tb = np.where(has, tgt_ball, 1)
    sidx = np.arange(S)
    C = balls[:, 0]  # [S, 2]
    O = balls[sidx, tb]  # [S, 2]
    P = pocket_targets(table, R)  # [6, 2]
    tol = _tolerance(table, R)  # [6]
    out = [[] for _ in range(S)]

    def skip_for(k, extra=None):
        sk = np.zeros((S, k, 10), bool)
        sk[:, :, 0] = True
        sk[sidx, :, tb] = True
        if extra is not None:
            sk |= extra
        return sk

    def add(mask, kind, pocket, phi, cut, dc, do, diff, paths, via=None):
        for s, k in zip(*np.nonzero(mask)):
            out[s].append(
                Macro(
                    kind,
                    int(pocket[k]),
                    float(phi[s, k]),
                    float(cut[s, k]),
                    float(dc[s, k]),
                    float(do[s, k]),
                    float(diff[s, k]),
                    np.array([p[s, k] for p in paths]),
                    int(tb[s]),
                    -1 if via is None else int(via[k]),
                )
            )

    # --- direct: K = 6 pockets ----------------------------------------------------------
    pk6 = np.arange(6)
    Ob = np.broadcast_to(O[:, None], (S, 6, 2))
    Cb = np.broadcast_to(C[:, None], (S, 6, 2))
    Pb = np.broadcast_to(P[None], (S, 6, 2))
    G = Ob - 2 * R * _unit(Pb - Ob)
    cut = _cut(G - Cb, Pb - Ob)
    d_cue = np.linalg.norm(G - Cb, axis=-1)
    d_obj = np.linalg.norm(Pb - Ob, axis=-1)
    skip6 = skip_for(6)
    if "direct" in kinds:
        ok = has[:, None] & (cut < MAX_CUT_DEG)
        ok = _balls_clear(Cb, G, balls, on, skip6, R, ok)
        ok = _balls_clear(Ob, Pb, balls, on, skip6, R, ok)
        ok = _cushion_clear(Ob, Pb, table, R, ok)
        ok = _cushion_clear(Cb, G, table, R, ok)
        diff = _difficulty(d_cue, d_obj, cut, tol[None])
        add(ok, "direct", pk6, _angle(G - Cb), cut, d_cue, d_obj, diff, [Cb, G, Ob, Pb])
    # --- bank and kick: K = 4 rails x 6 pockets -------------------------------------------
    rails = _rails(table, R)
    pk24 = np.tile(pk6, len(rails))
    tol24 = np.tile(tol, len(rails))[None]
    rep = lambda a: np.concatenate([a] * len(rails), axis=1)  # noqa: E731  [S,6,.]->[S,24,.]
    C24, O24, P24, G24 = rep(Cb), rep(Ob), rep(Pb), rep(G)
    skip24 = skip_for(24)
    if "bank" in kinds:
        B = np.concatenate([_bank_point(Ob, Pb, ax, val, BANK_E) for ax, val in rails], axis=1)
        on_rail = np.concatenate(
            [_on_rail(B[:, 6 * i : 6 * i + 6], ax, table, R) for i, (ax, _) in enumerate(rails)],
            axis=1,
        )
        Gm = O24 - 2 * R * _unit(B - O24)
        cutm = _cut(Gm - C24, B - O24)
        dcm = np.linalg.norm(Gm - C24, axis=-1)
        dom = np.linalg.norm(B - O24, axis=-1) + np.linalg.norm(P24 - B, axis=-1)
        ok = has[:, None] & (cutm < MAX_CUT_DEG) & on_rail
        Bs = np.nan_to_num(B)
        ok = _balls_clear(C24, Gm, balls, on, skip24, R, ok)
        ok = _balls_clear(O24, Bs, balls, on, skip24, R, ok)
        ok = _balls_clear(Bs, P24, balls, on, skip24, R, ok)
        ok = _cushion_clear(Bs, P24, table, R, ok)
        diff = BANK_PENALTY * _difficulty(dcm, dom, cutm, tol24)
        add(ok, "bank", pk24, _angle(Gm - C24), cutm, dcm, dom, diff, [C24, Gm, O24, Bs, P24])
    if "kick" in kinds:
        K = np.concatenate([_bank_point(Cb, G, ax, val, BANK_E) for ax, val in rails], axis=1)
        on_rail = np.concatenate(
            [_on_rail(K[:, 6 * i : 6 * i + 6], ax, table, R) for i, (ax, _) in enumerate(rails)],
            axis=1,
        )
        Ks = np.nan_to_num(K)
        cutk = _cut(G24 - Ks, P24 - O24)  # cut angle as the cue ball arrives from the rail
        dck = np.linalg.norm(Ks - C24, axis=-1) + np.linalg.norm(G24 - Ks, axis=-1)
        do24 = rep(d_obj[..., None])[..., 0]
        ok = has[:, None] & (cutk < KICK_MAX_CUT_DEG) & on_rail
        ok = _balls_clear(C24, Ks, balls, on, skip24, R, ok)
        ok = _balls_clear(Ks, G24, balls, on, skip24, R, ok)
        ok = _balls_clear(O24, P24, balls, on, skip24, R, ok)
        ok = _cushion_clear(O24, P24, table, R, ok)
        diff = KICK_PENALTY * _difficulty(dck, do24, cutk, tol24)
        add(ok, "kick", pk24, _angle(Ks - C24), cutk, dck, do24, diff, [C24, Ks, G24, O24, P24])
    # --- combinations: ball on -> ball X -> pocket; K = 9 partners x 6 pockets ------------
    if "combo" in kinds:
        xs = np.repeat(np.arange(1, 10), 6)  # [54] partner ball of each candidate
        pk54 = np.tile(pk6, 9)
        X = balls[:, xs]  # [S, 54, 2]
        P54 = np.broadcast_to(P[pk54][None], (S, 54, 2))
        O54 = np.broadcast_to(O[:, None], (S, 54, 2))
        C54 = np.broadcast_to(C[:, None], (S, 54, 2))
        okx = has[:, None] & on[:, xs] & (tb[:, None] != xs[None])
        GX = X - 2 * R * _unit(P54 - X)  # where the ball on must be when it hits X
        GA = O54 - 2 * R * _unit(GX - O54)  # ghost for the cue ball
        cut1 = _cut(GA - C54, GX - O54)
        cut2 = _cut(GX - O54, P54 - X)
        dca = np.linalg.norm(GA - C54, axis=-1)
        dx = np.linalg.norm(P54 - X, axis=-1)
        ok = okx & (cut1 < COMBO_MAX_CUTS_DEG[0]) & (cut2 < COMBO_MAX_CUTS_DEG[1])
        skipx = np.zeros((S, 54, 10), bool)
        skipx[:, np.arange(54), xs] = True
        skip54 = skip_for(54)
        ok = _balls_clear(C54, GA, balls, on, skip54, R, ok)
        ok = _balls_clear(O54, GX, balls, on, skip54 | skipx, R, ok)
        ok = _balls_clear(X, P54, balls, on, skip54 | skipx, R, ok)
        ok = _cushion_clear(X, P54, table, R, ok)
        d1 = np.linalg.norm(GX - O54, axis=-1)
        diff = COMBO_PENALTY * _difficulty(dca, d1 + dx, np.maximum(cut1, cut2), tol[pk54][None])
        add(
            ok,
            "combo",
            pk54,
            _angle(GA - C54),
            cut1,
            dca,
            d1 + dx,
            diff,
            [C54, GA, O54, GX, X, P54],
            xs,
        )
    # --- safe hits when nothing above is feasible ----------------------------------------
    for s in range(S):
        if not has[s]:
            continue
        if not out[s]:
            out[s] = _fallback(balls[s], on[s], int(tb[s]), table, R, max_per_state)
            continue
        out[s].sort(key=lambda m: m.difficulty)
        if max_per_state:
            out[s] = out[s][:max_per_state]
    return out


def _fallback(balls, on, target, table, R, max_per_state):
    """Omega(s) of a state where no aiming path is feasible: its safe hits, easiest first."""
    res = sorted(safe_macros(balls, on, target, table, R), key=lambda m: m.difficulty)
    return res[:max_per_state] if max_per_state else res


def _macros_kernel(balls, on, table, R, kinds, max_per_state, lazy=False):
    """``macros_batch`` through ``omega.kernel.omega_kernel``: same candidates, same order, and
    (cut, distances and difficulty computed here from the kernel's path points with the same
    numpy functions) the same numbers to the bit."""
    runtime.init()
    S = balls.shape[0]
    tb = ball_on(on)
    env = table.kernel_env(
        (R, table.w, table.l, BANK_E, MAX_CUT_DEG, KICK_MAX_CUT_DEG, *COMBO_MAX_CUTS_DEG)
        + tuple(float(k in kinds) for k in KERNEL_KINDS)
    )
    out_k = np.zeros((max(S, 1), K.N_CAND, K.O_SIZE))
    if S:
        inp = np.concatenate([balls.reshape(S, 20), on, tb[:, None]], axis=1).astype(np.float64)
        serial = runtime.serial_launch(S, runtime.current(), K.SERIAL_MAX_STATES)
        with runtime.first_launch(("omega", serial), K.omega_kernel):
            K.omega_kernel(np.ascontiguousarray(inp), env, out_k, serial)
    ok = out_k[:S, :, K.O_OK] > 0.5
    path = out_k[:S, :, K.O_PATH :].reshape(S, K.N_CAND, K.N_PATH, 2)
    # Feasible candidates in state-major, candidate order (the numpy code's append order).
    si, ci = np.nonzero(ok)
    pts = path[si, ci]  # [n, 6, 2]
    v = pts[:, 1:] - pts[:, :-1]  # [n, 5, 2] segment vectors
    cand = _KERNEL_CANDIDATES[ci]  # [n, 7] kind, pocket, via, npts, aim, obj, far
    kind_of, obj, far = cand[:, 0], cand[:, 5], cand[:, 6]
    # Segment lengths, and unit vectors from them: _unit on the segments' own numbers, so
    # the cuts below are _cut's to the bit.
    norm = np.linalg.norm(v, axis=-1)  # [n, 5]
    u = _unit(v, norm)
    # Per kind (see macros_batch), the cut is between the cue ball's last leg (segment aim)
    # and the object ball's first (segment obj); a combination also cuts the partner
    # (segments 2 and 4) and is rated by the worse cut.
    r = np.arange(len(ci))
    cut = _cut_of_units(u[r, cand[:, 4]], u[r, obj])
    cut2 = _cut_of_units(u[:, 2], u[:, 4])  # a combination's partner cut (unused otherwise)
    # The kernel tested the cut limits with a little slack; the exact test is numpy's.
    keep = (cut < _KERNEL_CUT_LIMIT[kind_of]) & ((kind_of != 3) | (cut2 < COMBO_MAX_CUTS_DEG[1]))
    if not keep.all():
        si, ci, pts, v, norm, cand, cut, cut2 = (
            a[keep] for a in (si, ci, pts, v, norm, cand, cut, cut2)
        )
        kind_of, obj, far = cand[:, 0], cand[:, 5], cand[:, 6]
        r = np.arange(len(si))
    worst = np.where(kind_of == 3, np.maximum(cut, cut2), cut)
    # d_obj is segment obj plus, for banks and combinations, segment far (x + 0.0 is x, so
    # the sums match numpy's to the bit).
    d_cue = norm[:, 0] + np.where(kind_of == 2, norm[:, 1], 0.0)
    d_obj = norm[r, obj] + np.where(far >= 0, norm[r, far], 0.0)
    tol = _tolerance(table, R)[cand[:, 1]]
    diff = _KERNEL_PENALTY[ci] * _difficulty(d_cue, d_obj, worst, tol)
    # Easiest first within each state; lexsort is stable, so ties keep candidate order.
    order = np.lexsort((diff, si))
    si = si[order]
    if max_per_state:
        # Only each state's easiest max_per_state rows are kept (and held by lazy sets).
        rank = np.arange(len(si)) - np.searchsorted(si, si)
        order = order[rank < max_per_state]
        si = si[rank < max_per_state]
    start = np.searchsorted(si, np.arange(S + 1))
    cols = _Columns(order, diff[order], pts, v[:, 0], cand, cut, d_cue, d_obj)
    out = [[] for _ in range(S)]
    for s in np.nonzero(tb >= 0)[0].tolist():
        lo, hi = int(start[s]), int(start[s + 1])
        if lo == hi:
            out[s] = _fallback(balls[s], on[s], int(tb[s]), table, R, max_per_state)
            continue
        ms = MacroSet(cols, lo, hi, int(tb[s]))
        out[s] = ms if lazy else ms._list()
    return out


def _kernel_candidates():
    """Per aim_kernel candidate [108, 7] int: kind index, pocket, combination partner (-1),
    path length, and the segments its difficulty is computed from (path point i -> i + 1):
    the cue ball's last leg, the object ball's first, the object ball's second (-1: none);
    and [108] its difficulty penalty."""
    c = np.arange(108)
    kind_of = np.select([c < 6, c < 30, c < 54], [0, 1, 2], 3)
    blk = c - np.array([0, 6, 30, 54])[kind_of]
    via = np.where(kind_of == 3, blk // 6 + 1, -1)
    aim = np.array([0, 0, 1, 0])[kind_of]
    obj = np.array([2, 2, 3, 2])[kind_of]
    far = np.array([-1, 3, -1, 4])[kind_of]
    npts = np.array([4, 5, 5, 6])[kind_of]
    pen = np.array([1.0, BANK_PENALTY, KICK_PENALTY, COMBO_PENALTY])[kind_of]
    return np.stack([kind_of, blk % 6, via, npts, aim, obj, far], axis=1), pen


_KERNEL_CANDIDATES, _KERNEL_PENALTY = _kernel_candidates()
# The cut limit of each kind index (a combination's first cut; its second is tested apart).
_KERNEL_CUT_LIMIT = np.array([MAX_CUT_DEG, MAX_CUT_DEG, KICK_MAX_CUT_DEG, COMBO_MAX_CUTS_DEG[0]])


def safe_macros(balls, on, target, table, R):
    """A full hit and two half-ball hits on the ball on, and one-rail kicks at its centre."""
    C, O = balls[0], balls[target]
    cx, cy, ox, oy = float(C[0]), float(C[1]), float(O[0]), float(O[1])
    dist = math.hypot(ox - cx, oy - cy)
    base = math.degrees(math.atan2(oy - cy, ox - cx))
    skip = np.zeros((1, 1, 10), bool)
    skip[0, 0, [0, target]] = True
    # The straight line to the ball on is the same for all three hits: test it once.
    ok = bool(
        _balls_clear(
            C[None, None], O[None, None], balls[None], on[None], skip, R, np.ones((1, 1), bool)
        )[0, 0]
    )
    half = math.degrees(math.asin(min(R / max(dist, 2 * R), 1.0)))
    res = []
    for off in (0.0, half, -half):
        if ok or off == 0.0:
            res.append(
                Macro(
                    "safe",
                    -1,
                    (base + off) % 360,
                    abs(off),
                    dist,
                    0.0,
                    SAFE_DIFFICULTY * (1 + abs(off) / 90 + (0 if ok else 1)),
                    np.array([C, O]),
                    target,
                )
            )
    for axis, value in _rails(table, R):
        # Aim at the ball on's mirror image in the rail line; the cue ball meets the line
        # where the straight path to the image crosses it (strictly between the two).
        mx, my = (2 * value - ox, oy) if axis == 0 else (ox, 2 * value - oy)
        da = (cx, cy)[axis] - value
        db = (mx, my)[axis] - value
        if da == db:
            continue
        t = da / (da - db)
        if not 0 < t < 1:
            continue
        k = np.array([cx + t * (mx - cx), cy + t * (my - cy)])
        res.append(
            Macro(
                "safe",
                -1,
                math.degrees(math.atan2(my - cy, mx - cx)) % 360.0,
                0.0,
                math.hypot(mx - cx, my - cy),
                0.0,
                SAFE_DIFFICULTY * 3,
                np.array([C, k, O]),
                target,
            )
        )
    return res


def macros(balls, on_table, table: Table | str | None = None, **kw) -> list:
    """Omega(s) for one state: balls [10, 2], on_table [10] -> list of Macro, easiest first.

    ``table``: a Table or a preset's name ("9ft"). The position is checked first
    (``physics.validate_positions``: an InputError for a ball at NaN or off the cloth, two
    balls overlapping or no cue ball), as ``simulate_shots`` checks it."""
    table = as_table(table)
    try:
        b = np.asarray(balls, dtype=np.float64)
        on = np.asarray(on_table, dtype=bool)
    except (TypeError, ValueError) as e:
        raise InputError(f"balls must be numbers [10, 2]: {e}", field="balls") from None
    if b.shape != (10, 2) or on.shape != (10,):
        raise InputError(
            f"one state is balls [10, 2] and on_table [10], got {b.shape} and {on.shape}",
            field="balls",
        )
    R = kw.get("R", DEFAULT.ball.R)
    clearance = _LEAST_CLEARANCE * R / DEFAULT.ball.R
    validate_positions(b[None], on[None], table, R, clearance, ids=[None])  # one state, no shot
    return macros_batch(b[None], on[None], table, **kw)[0]


# The nearest a resting ball may be to a nose under either contact geometry (the exact one's):
# a position legal for some physics is not refused here.
_LEAST_CLEARANCE = min(
    PhysicsParams(cushion_geometry=g).cushion_clearance for g in CUSHION_GEOMETRIES
)
