"""Next-event times for one ball of one shot: its transition, its first contact with a cushion
nose, a jaw or a pocket, and its first contact with every other ball.

Times are absolute (seconds since the strike) and cached in the workspace; an event only
invalidates the entries of the balls it touched, so every event re-scans at most
two balls. Every contact is sought only within the window where both polynomial paths hold
(until the next transition of either ball).
"""

import taichi as ti

from ninepool_ti.physics.kernels import layout as L
from ninepool_ti.physics.kernels.motion import accel, transition_dt
from ninepool_ti.physics.kernels.roots import first_contact, first_quadratic


@ti.func
def pair_index(i, j):
    """Index of the unordered pair (i, j), i != j, in [0, NPAIRS)."""
    a, b = ti.min(i, j), ti.max(i, j)
    return a * (2 * L.NB - a - 1) // 2 + (b - a - 1)


@ti.func
def translating(st):
    return st == L.SLIDING or st == L.ROLLING


@ti.func
def n_lin(env: ti.template()):
    return ti.cast(env[L.E_NLIN], ti.i32)


@ti.func
def n_jaw(env: ti.template()):
    return ti.cast(env[L.E_NJAW], ti.i32)


@ti.func
def lin_at(env: ti.template(), q, c):
    """Coordinate c (x1, y1, x2, y2) of cushion nose q."""
    return env[L.E_TABLE + 4 * q + c]


@ti.func
def jaw_at(env: ti.template(), q, c):
    """Coordinate c (x, y, r) of jaw q."""
    return env[L.E_TABLE + 4 * n_lin(env) + 3 * q + c]


@ti.func
def pocket_at(env: ti.template(), q, c):
    """Coordinate c (x, y, r) of pocket q."""
    return env[L.E_TABLE + 4 * n_lin(env) + 3 * n_jaw(env) + 3 * q + c]


@ti.func
def side_at(env: ti.template(), q):
    """+1.0 where the cloth lies left of cushion nose q going (x1, y1) -> (x2, y2), else -1.0."""
    return env[L.E_TABLE + 4 * n_lin(env) + 3 * n_jaw(env) + 3 * L.N_POCKETS + q]


@ti.func
def frame_at(env: ti.template(), q, c):
    """Component c of cushion nose q's unit direction (0, 1) and its length (2)
    (``Table.nose_frames``)."""
    return env[L.E_TABLE + 5 * n_lin(env) + 3 * n_jaw(env) + 3 * L.N_POCKETS + 3 * q + c]


@ti.func
def scan_ball(
    bs: ti.template(),
    bi: ti.template(),
    pt: ti.template(),
    n,
    i,
    t,
    prm: ti.template(),
):
    """Refresh ball i's cached transition, environment and pair times at time t. ``prm`` is
    the kernel's ``env`` vector: parameters, then the table (layout.E_*)."""
    R = prm[L.P_R]
    Rc = prm[L.P_CU_DET]  # centre-to-nose-edge distance (horizontal) at a cushion contact
    st = bi[n, i, 0]
    bs[n, i, L.BS_T] = L.INF
    bs[n, i, L.BS_ENV] = L.INF
    bi[n, i, 2] = -1
    bi[n, i, 3] = -1
    if st == L.POCKETED:
        for j in range(L.NB):
            if j != i:
                pt[n, pair_index(i, j)] = L.INF
    else:
        dti = transition_dt(bs, bi, n, i, prm)
        if st != L.STATIONARY:
            bs[n, i, L.BS_T] = t + dti
        win_i = dti if translating(st) else L.INF
        ri = ti.Vector([bs[n, i, 0], bs[n, i, 1]])
        vi = ti.Vector([bs[n, i, 2], bs[n, i, 3]])
        ai = accel(bs, bi, n, i, prm)
        best = L.INF
        # Straight cushion noses: the distance to the nose line is a quadratic in time; contact
        # when it is Rc (P_CU_DET), as for the jaws below (Rc + r from the jaw's centre).
        if translating(st):
            for k in range(n_lin(prm)):
                p1 = ti.Vector([lin_at(prm, k, 0), lin_at(prm, k, 1)])
                ln = frame_at(prm, k, 2)
                th = ti.Vector([frame_at(prm, k, 0), frame_at(prm, k, 1)])
                nh = ti.Vector([-th[1], th[0]])
                s0 = nh.dot(ri - p1)
                s1 = nh.dot(vi)
                s2 = 0.5 * nh.dot(ai)
                # Signed distance on the cloth side: a ball beyond the line (in a pocket mouth)
                # meets the nose only once back on the cloth side, whichever side it is on now.
                sg = side_at(prm, k)
                h0 = sg * s0 - Rc
                lam0 = th.dot(ri - p1)
                over = lam0 >= 0.0 and lam0 <= ln
                # Over the nose (lam0 in [0, ln]) at contact distance (h0 <= 0) and leaving it, a
                # bounce just resolved; if the friction of the ball's spin pulls it back, it is
                # at the nose again at the positive root of sg s2 t^2 + sg s1 t = 0 (arriving at
                # the speed it left with). Within contact distance of the line but beyond the
                # nose's end (a pocket mouth) the ball touches nothing: it reaches the nose when
                # h falls back through 0 from h0 < 0 (a strong curve can bring it over the nose).
                qc = ti.max(h0, 0.0) if over else h0
                tau = first_quadratic(sg * s2, sg * s1, qc, ti.min(win_i, best))
                if h0 <= 0.0 and over:
                    if sg * s1 < -L.V_APPROACH_MIN:
                        tau = 0.0  # touching and approaching: the contact is now
                    elif sg * s1 <= 0.0:
                        tau = L.INF  # touching, not leaving: no return to find
                if tau < best:
                    pc = ri + vi * tau + ai * (0.5 * tau * tau)
                    lam = th.dot(pc - p1)
                    if lam >= 0.0 and lam <= ln:
                        best = tau
                        bi[n, i, 2] = L.ENV_LINEAR
                        bi[n, i, 3] = k
        # Balls, jaws and pockets: one quartic call site for all of them (compile time).
        nj = n_jaw(prm)
        for k in range(L.NB + nj + L.N_POCKETS):
            use = 0
            A = ti.Vector([0.0, 0.0])
            B = ti.Vector([0.0, 0.0])
            C = ti.Vector([0.0, 0.0])
            D = 0.0
            T = L.INF
            T_rej = L.INF
            if k < L.NB:
                j = k
                if j != i:
                    sj = bi[n, j, 0]
                    # Two balls rescanned in one pass share their pair: the later scan computes
                    # it, once both transition windows are fresh.
                    done = bi[n, j, 1] == 1 and j > i
                    if sj == L.POCKETED or (not translating(st) and not translating(sj)):
                        pt[n, pair_index(i, j)] = L.INF
                    elif not done:
                        use = 1
                        win_j = L.INF
                        if translating(sj):
                            win_j = bs[n, j, L.BS_T] - t
                        T = ti.min(win_i, win_j)
                        # A contact after either ball's next cushion or pocket event is never
                        # taken: that event rescans the ball, and the pair with it. (j's cached
                        # time is fresh: j is not due for a rescan, or was rescanned first.)
                        env_j = bs[n, j, L.BS_ENV] - t if translating(sj) else L.INF
                        T_rej = ti.min(T, ti.min(best, env_j))
                        aj = accel(bs, bi, n, j, prm)
                        C = ti.Vector([bs[n, j, 0], bs[n, j, 1]]) - ri
                        B = ti.Vector([bs[n, j, 2], bs[n, j, 3]]) - vi
                        A = 0.5 * (aj - ai)
                        D = 2.0 * R
            elif translating(st):
                use = 2
                T = ti.min(win_i, best)
                T_rej = T
                A = 0.5 * ai
                B = vi
                if k < L.NB + nj:
                    q = k - L.NB
                    C = ri - ti.Vector([jaw_at(prm, q, 0), jaw_at(prm, q, 1)])
                    D = Rc + jaw_at(prm, q, 2)
                else:
                    q = k - L.NB - nj
                    C = ri - ti.Vector([pocket_at(prm, q, 0), pocket_at(prm, q, 1)])
                    D = pocket_at(prm, q, 2)
            if use > 0:
                tau = first_contact(A, B, C, D, ti.min(T, 1.0e6), ti.min(T_rej, 1.0e6))
                if use == 1:
                    pt[n, pair_index(i, k)] = t + tau if tau < L.INF else L.INF
                elif tau < best:
                    best = tau
                    if k < L.NB + nj:
                        bi[n, i, 2] = L.ENV_JAW
                        bi[n, i, 3] = k - L.NB
                    else:
                        bi[n, i, 2] = L.ENV_POCKET
                        bi[n, i, 3] = k - L.NB - nj
        if best < L.INF:
            bs[n, i, L.BS_ENV] = t + best
