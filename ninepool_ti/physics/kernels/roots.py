"""First entering roots of contact functions.

Two centres (or a centre and a fixed circle) move as p(t) = A t^2 + B t + C relative to each
other; they touch when f(t) = |p(t)|^2 - D^2 = 0. f is a quartic. Rather than a closed-form quartic
(whose cancellation loses roots: pooltool issues #154, #217), we split [0, T] where f is monotone
-- the roots of f'' in closed form, then the roots of f' on each piece where f' is monotone -- and
refine the first piece on which f falls from positive to non-positive. f and f' are evaluated in
vector form, never from the expanded coefficients.
"""

import taichi as ti

from ninepool_ti.physics.kernels import layout as L

_ITERS = 100
# A piece is skipped only where the lower bound of f exceeds this fraction of D^2 (f's rounding
# is ~1e-16 of |p|^2): a grazing pass closer than that is refined as before.
_SKIP_MARGIN = 1.0e-8


@ti.func
def _f(A, B, C, D, t):
    p = (A * t + B) * t + C
    return p.dot(p) - D * D


@ti.func
def _df(A, B, C, t):
    p = (A * t + B) * t + C
    return 2.0 * p.dot(2.0 * A * t + B)


@ti.func
def _refine(A, B, C, D, lo, hi, flo, fhi, deriv):
    """Bracketed root of f (deriv=0) or f' (deriv=1) on [lo, hi] where the sign changes.

    Alternates a secant step with a bisection so the bracket at least halves every two steps.
    Returns the end of the final bracket on the side of ``lo`` (for f: still not touching).
    """
    a, b, fa, fb = lo, hi, flo, fhi
    for k in range(_ITERS):
        if b - a <= L.ROOT_RTOL * ti.max(1.0, ti.abs(b)):
            break
        m = 0.5 * (a + b)
        if k % 2 == 0 and fa != fb:
            s = a - fa * (b - a) / (fb - fa)
            if s > a and s < b:
                m = s
        fm = _f(A, B, C, D, m) if deriv == 0 else _df(A, B, C, m)
        if (fm > 0.0) == (fa > 0.0):
            a, fa = m, fm
        else:
            b, fb = m, fm
    return a


@ti.func
def _may_touch(A, B, C, D, T):
    """False only where |A t^2 + B t + C| > D on all of [0, T]: the line C + B t stays farther
    than D + |A| T^2 from 0 (|A| bounded by its 1-norm, the margin far above f's rounding)."""
    s = 0.0
    bb = B.dot(B)
    if bb > 0.0:
        s = ti.min(ti.max(-C.dot(B) / bb, 0.0), T)
    q = C + B * s
    lim = (D + (ti.abs(A[0]) + ti.abs(A[1])) * T * T) * (1.0 + _SKIP_MARGIN) + _SKIP_MARGIN * D
    return q.dot(q) <= lim * lim


@ti.func
def first_contact(A, B, C, D, T, T_reject):
    """First t in [0, T] where |A t^2 + B t + C| falls to D while approaching (L.INF if none).

    A, B, C are 2-vectors. A pair already touching (f(0) <= 0) and approaching returns 0; one
    touching and separating is ignored until it separates and comes back. A contact that cannot
    come before ``T_reject`` (<= T) is not sought (L.INF): the caller knows it would come after
    an event that makes it look again; one before it is found on [0, T] as if T_reject were T.
    """
    res = L.INF
    f0 = _f(A, B, C, D, 0.0)
    d0 = 2.0 * C.dot(B)
    cn = C.norm()
    # Cheap rejection: the gap cannot close within T.
    reach = B.norm() * T + A.norm() * T * T
    if T > 0.0 and _may_touch(A, B, C, D, T_reject) and cn - D <= reach:
        # Touching and approaching faster than V_APPROACH_MIN: contact now. Slower approaches
        # are rounding noise of a resolved contact; taking them would loop at one instant.
        if f0 <= 0.0 and d0 < -2.0 * D * L.V_APPROACH_MIN:
            res = 0.0
        else:
            # f''(t)/2 = 6 A.A t^2 + 6 A.B t + (B.B + 2 A.C): its roots split [0, T] into pieces
            # where f' is monotone.
            qa = 6.0 * A.dot(A)
            qb = 6.0 * A.dot(B)
            qc = B.dot(B) + 2.0 * A.dot(C)
            z1, z2 = T, T
            if qa > 0.0:
                disc = qb * qb - 4.0 * qa * qc
                if disc > 0.0:
                    sq = ti.sqrt(disc)
                    q = -0.5 * (qb + (sq if qb >= 0.0 else -sq))
                    r1 = q / qa
                    r2 = qc / q if q != 0.0 else r1
                    lo_r, hi_r = ti.min(r1, r2), ti.max(r1, r2)
                    if lo_r > 0.0 and lo_r < T:
                        z1 = lo_r
                    if hi_r > 0.0 and hi_r < T:
                        z2 = hi_r
                    if z1 == T:
                        z1 = z2
                        z2 = T
            elif qb != 0.0:
                r = -qc / qb
                if r > 0.0 and r < T:
                    z1 = r
            a, fa = 0.0, f0
            found = 0
            lo = 0.0
            for piece in range(3):
                hi = z1 if piece == 0 else (z2 if piece == 1 else T)
                if found == 0 and hi > lo:
                    glo = _df(A, B, C, lo)
                    ghi = _df(A, B, C, hi)
                    crit = hi
                    if (glo > 0.0) != (ghi > 0.0) and glo != 0.0 and ghi != 0.0:
                        # f' changes sign inside: refine its root, unless f cannot reach 0 on
                        # the piece from fa > 0 (most pairs, jaws and pockets pass at a
                        # distance). On a piece f' is monotone: rising (f convex), f lies above
                        # its tangents at lo and hi, whose crossing bounds its minimum; falling
                        # (f concave), its minimum is at an end. Either way no root is skipped:
                        # the old refinement then found none.
                        skip = 0
                        if fa > 0.0:
                            fhi = _f(A, B, C, D, hi)
                            if fhi > 0.0:
                                if glo > 0.0:
                                    skip = 1
                                else:
                                    ts = (fhi - fa + glo * lo - ghi * hi) / (glo - ghi)
                                    if fa + glo * (ts - lo) > _SKIP_MARGIN * D * D:
                                        skip = 1
                        if skip == 0:
                            crit = _refine(A, B, C, D, lo, hi, glo, ghi, 1)
                    for sub in range(2):
                        b = crit if sub == 0 else hi
                        if found == 0 and b > a:
                            fb = _f(A, B, C, D, b)
                            if fa > 0.0 and fb <= 0.0:
                                res = _refine(A, B, C, D, a, b, fa, fb, 0)
                                found = 1
                            a, fa = b, fb
                lo = hi
    return res


@ti.func
def first_quadratic(qa, qb, qc, T):
    """Smallest t in (0, T] where qa t^2 + qb t + qc falls through 0 (L.INF if none).

    From qc > 0 that is the first root. From qc <= 0 (a ball already within contact distance of
    a nose line, or on it) only a concave path (qa < 0) rises and falls back: its larger root.
    """
    res = L.INF
    if qa == 0.0:
        if qb < 0.0 and qc > 0.0:
            t = -qc / qb
            if t <= T:
                res = t
    else:
        disc = qb * qb - 4.0 * qa * qc
        if disc >= 0.0 and (qc > 0.0 or qa < 0.0):
            sq = ti.sqrt(disc)
            q = -0.5 * (qb + (sq if qb >= 0.0 else -sq))
            r1 = q / qa
            r2 = qc / q if q != 0.0 else L.INF
            best = L.INF
            if qc > 0.0:
                if r1 > 0.0:
                    best = r1
                if r2 > 0.0 and r2 < best:
                    best = r2
            else:
                hi = ti.max(r1, r2) if q != 0.0 else r1
                if hi > 0.0:
                    best = hi
            if best <= T:
                res = best
    return res
