"""Collision models, one function each. Velocities are changed in place in the workspace.

Vectors here are 3-D (x, y, z up); the ball is kept on the cloth after every impact (vz = 0),
as pooltool does.
"""

import math

import taichi as ti

from ninepool_ti.physics.kernels import layout as L
from ninepool_ti.physics.kernels.motion import slip


@ti.func
def classify(bs: ti.template(), bi: ti.template(), n, i, prm: ti.template()):
    """Set ball i's motion state from its velocities (after an impulse or a transition)."""
    R = prm[L.P_R]
    v = ti.Vector([bs[n, i, 2], bs[n, i, 3]])
    u = slip(bs, n, i, R)
    st = L.STATIONARY
    if u.norm() > L.EPS_V:
        st = L.SLIDING
    elif v.norm() > L.EPS_V:
        st = L.ROLLING
        bs[n, i, 4] = -v[1] / R
        bs[n, i, 5] = v[0] / R
    elif ti.abs(bs[n, i, 6]) > L.EPS_W:
        st = L.SPINNING
        bs[n, i, 2], bs[n, i, 3], bs[n, i, 4], bs[n, i, 5] = 0.0, 0.0, 0.0, 0.0
    else:
        for k in ti.static(range(2, 7)):
            bs[n, i, k] = 0.0
    bi[n, i, 0] = st


@ti.func
def get_vw(bs: ti.template(), n, i):
    v = ti.Vector([bs[n, i, 2], bs[n, i, 3], 0.0])
    w = ti.Vector([bs[n, i, 4], bs[n, i, 5], bs[n, i, 6]])
    return v, w


@ti.func
def set_vw(bs: ti.template(), n, i, v, w):
    bs[n, i, 2], bs[n, i, 3] = v[0], v[1]
    bs[n, i, 4], bs[n, i, 5], bs[n, i, 6] = w[0], w[1], w[2]


@ti.func
def strike(bs: ti.template(), n, V0, phi_deg, theta_deg, a, b, prm: ti.template()):
    """Cue strike on ball 0 (Alciatore TP A-30, instantaneous point contact; squirt TP A-31).

    The tip contact Q = R (a, sqrt(1 - a^2 - b^2), b) in the cue frame is tilted by the elevation
    theta; with a', b', c' its tilted components the ball speed is
    v = 2 V0 / (1 + m/M + 5/(2R^2) (a'^2 + b'^2 cos^2 th + c'^2 sin^2 th - 2 b' c' cos th sin th)),
    the spin w = v / (2/5 R^2) (b' cos th - c' sin th, a' sin th, -a' cos th), and the launch
    direction turns by the squirt angle -atan(2.5 a sqrt(1 - a^2) / (1 + m/m_e + 2.5 (1 - a^2))).
    Only the horizontal part of the velocity is kept: the ball does not jump.
    """
    R, m, M = prm[L.P_R], prm[L.P_M], prm[L.P_CUE_M]
    th = theta_deg * (math.pi / 180.0)
    cth, sth = ti.cos(th), ti.sin(th)
    cn = ti.sqrt(ti.max(0.0, 1.0 - a * a - b * b))
    ap = a * R
    cp = R * (cn * cth - b * sth)
    bp = R * (cn * sth + b * cth)
    den = (
        1.0
        + m / M
        + 2.5 / (R * R) * (ap * ap + (bp * cth) ** 2 + (cp * sth) ** 2 - 2.0 * bp * cp * cth * sth)
    )
    v = 2.0 * V0 / den
    # Cue frame: the ball leaves along -y; rotate by phi + 90 deg into the table frame.
    vxc, vyc = 0.0, -v * cth
    wc = v / (0.4 * R * R) * ti.Vector([bp * cth - cp * sth, ap * sth, -ap * cth])
    al = phi_deg * (math.pi / 180.0) + 0.5 * math.pi
    ca, sa = ti.cos(al), ti.sin(al)
    vx = vxc * ca - vyc * sa
    vy = vxc * sa + vyc * ca
    if prm[L.P_SQUIRT] > 0.5:
        sq = -ti.atan2(
            2.5 * a * ti.sqrt(ti.max(0.0, 1.0 - a * a)),
            1.0 + m / prm[L.P_END_M] + 2.5 * (1.0 - a * a),
        )
        cs, ss = ti.cos(sq), ti.sin(sq)
        vx, vy = vx * cs - vy * ss, vx * ss + vy * cs
    bs[n, 0, 2], bs[n, 0, 3] = vx, vy
    bs[n, 0, 4] = wc[0] * ca - wc[1] * sa
    bs[n, 0, 5] = wc[0] * sa + wc[1] * ca
    bs[n, 0, 6] = wc[2]


@ti.func
def ball_ball(bs: ti.template(), n, i, j, prm: ti.template()):
    """Ball-ball impact of equal balls i, j (instantaneous, in place).

    Normal: restitution e_b, momentum conserved. Tangential (frictional_inelastic, default):
    Coulomb friction at the contact with u_b = a + b exp(-c |slip|), Alciatore TP A-14's fit;
    the impulse is u_b times the normal impulse, unless that would reverse the slip, in which
    case the slip is stopped (impulse = -slip m/7, since a tangential impulse J changes the slip
    by 7 J / m for two equal solid spheres). frictionless_elastic: e = 1 and no friction.
    """
    R = prm[L.P_R]
    vi, wi = get_vw(bs, n, i)
    vj, wj = get_vw(bs, n, j)
    d = ti.Vector([bs[n, j, 0] - bs[n, i, 0], bs[n, j, 1] - bs[n, i, 1], 0.0])
    nh = d / d.norm()
    e = prm[L.P_EB]
    elastic = prm[L.P_BB_MODEL] > 0.5
    if elastic:
        e = 1.0
    vin = vi.dot(nh)
    vjn = vj.dot(nh)
    # Normal velocity change of ball i (and the opposite for j).
    dvn = 0.5 * (1.0 + e) * (vjn - vin)
    vi2 = vi + dvn * nh
    vj2 = vj - dvn * nh
    wi2, wj2 = wi, wj
    if not elastic:
        # Contact slip: surface of i at +R n against the surface of j at -R n, tangential part.
        ci = vi + wi.cross(R * nh)
        cj = vj + wj.cross(-R * nh)
        u = ci - cj
        u = u - u.dot(nh) * nh
        un = u.norm()
        if un > L.EPS_V:
            mu = prm[L.P_TA] + prm[L.P_TB] * ti.exp(-prm[L.P_TC] * un)
            jt = -mu * ti.abs(dvn) * u / un  # impulse per unit mass on ball i
            # Sticking if friction would overshoot the slip (it changes it by 7 jt).
            if 7.0 * mu * ti.abs(dvn) >= un:
                jt = -u / 7.0
            vi2 += jt
            vj2 -= jt
            dw = 2.5 / R * nh.cross(jt)
            wi2 += dw
            wj2 += dw
    # Zeno guard (as for cushions): a ball driven into another by its spin would otherwise
    # re-collide at ever shorter intervals; part at no less than V_REBOUND_MIN.
    sep = (vj2 - vi2).dot(nh)
    if sep < L.V_REBOUND_MIN:
        push = 0.5 * (L.V_REBOUND_MIN - sep)
        vi2 -= push * nh
        vj2 += push * nh
    set_vw(bs, n, i, vi2, wi2)
    set_vw(bs, n, j, vj2, wj2)


@ti.func
def _stronge_phase(t, e):
    # Phase angle of the restitution half of the impact (Stronge 2018, Ch. 5; omega_n = 1).
    return t / e + 0.5 * math.pi * (1.0 - 1.0 / e)


@ti.func
def _stronge_g(t, case, r, mu, e, eta2, wt, us, vs, ts, vn0):
    val = 0.0
    if case == 0:
        val = r * ti.abs(ti.sin(wt * t)) - mu * eta2 * wt * ti.sin(_stronge_phase(t, e))
    else:
        x = wt * (t - ts)
        val = ti.abs((us * ti.cos(x) - vs / wt * ti.sin(x)) / (mu * vn0)) - eta2 * ti.sin(
            _stronge_phase(t, e)
        )
    return val


@ti.func
def stronge_tangential(vt0, vn0, mu, e, omega_ratio):
    """Final tangential contact velocity of a compliant frictional impact on a half-space.

    Stronge's compliant model (W. J. Stronge, "Impact Mechanics", 2nd ed. 2018, §5.3) with
    normal and tangential springs; units where omega_n = 1, so t_c = pi/2 and the impact ends
    at (1 + e) t_c. vt0 <= 0, vn0 < 0 are the initial contact velocities; mass-matrix terms of a
    solid sphere: beta_n = 1, beta_t = 7/2; eta^2 = beta_t / omega_ratio^2. Three regimes: gross
    slip, initial stick (then slip), and slip-stick-slip; the time slip resumes is the first
    sign change of the stick-force margin, found by a scan and bisection.
    """
    beta = 3.5
    eta2 = beta / (omega_ratio * omega_ratio)
    wt = omega_ratio
    tc = 0.5 * math.pi
    tf = (1.0 + e) * tc
    r = vt0 / vn0
    vtf = 0.0
    if r > mu * ((1.0 + e) * beta - eta2 / e):
        vtf = vt0 - mu * vn0 * beta * (1.0 + e)
    else:
        case = 0
        us, vs, ts = 0.0, vt0, 0.0
        lo = tc
        if r >= mu * eta2:
            case = 1
            tau = 0.0
            if r <= mu * beta:
                x = ti.min(1.0, ti.max(-1.0, (r / mu - beta) / (eta2 - beta)))
                tau = 2.0 / math.pi * ti.acos(x)
            else:
                x = ti.min(1.0, ti.max(-1.0, (r / mu - beta) / (eta2 / e - e * beta)))
                tau = 2.0 / math.pi * (ti.acos(x) - 0.5 * math.pi * (1.0 - 1.0 / e)) * e
            ts = tc * tau
            if ts <= tc:
                us = -mu * vn0 * eta2 * ti.sin(ts)
                vs = vt0 - mu * beta * vn0 * (1.0 - ti.cos(ts))
            else:
                ph = _stronge_phase(ts, e)
                us = -mu * vn0 * eta2 * ti.sin(ph)
                vs = vt0 - mu * beta * vn0 * (1.0 - e * ti.cos(ph))
            lo = ti.max(tc, ts)
        tsl = tf
        if not (case == 0 and r == 0.0):
            # First point after `lo` where sticking can no longer hold.
            nscan = 32
            prev = lo
            hi = tf
            for k in range(1, nscan + 1):
                tk = lo + (tf - lo) * k / nscan
                if hi == tf and _stronge_g(tk, case, r, mu, e, eta2, wt, us, vs, ts, vn0) > 0.0:
                    hi = tk
                    prev = lo + (tf - lo) * (k - 1) / nscan
                    break
            a, b = prev, hi
            for _ in range(60):
                mid = 0.5 * (a + b)
                if _stronge_g(mid, case, r, mu, e, eta2, wt, us, vs, ts, vn0) > 0.0:
                    b = mid
                else:
                    a = mid
            tsl = 0.5 * (a + b)
        x = wt * (tsl - ts)
        vst = wt * us * ti.sin(x) + vs * ti.cos(x)
        vtf = vst + beta * mu * vn0 * e * (1.0 + ti.cos(_stronge_phase(tsl, e)))
    return vtf


@ti.func
def cushion(bs: ti.template(), n, i, nx, ny, r_jaw, prm: ti.template()):
    """Ball i hits a cushion whose horizontal normal (toward the ball) is (nx, ny); r_jaw is the
    jaw circle's radius (0 for a rail).

    The contact normal is tilted down toward the ball by theta, from the geometry that detected
    the contact (params.CUSHION_GEOMETRIES): the nose edge, at height h, is h - R above the
    centre and P_CU_DET from it horizontally, plus r_jaw where a jaw's normal starts at the jaw's
    centre. pooltool 0.6.0: tan(theta) = (h - R) / R on rails, (h - R) / (R + r_jaw) on jaws;
    exact: sin(theta) = (h - R) / R on both. Default: Stronge's compliant frictional impact
    (pooltool's default); option: Han 2005's impulse model (Mathavan et al. 2010, Eqs. 14-23),
    with Coulomb's limit on the sticking impulse and the slip direction for sliding.
    """
    R, m = prm[L.P_R], prm[L.P_M]
    e, mu = prm[L.P_EC], prm[L.P_FC]
    hz = prm[L.P_CU_DET] + prm[L.P_CU_JAW_C] * r_jaw
    dz = prm[L.P_CU_DZ]
    ln = ti.sqrt(hz * hz + dz * dz)
    s_t, c_t = dz / ln, hz / ln
    v, w = get_vw(bs, n, i)
    nxy = ti.Vector([nx, ny, 0.0])
    if prm[L.P_CU_MODEL] < 0.5:
        n3 = ti.Vector([nx * c_t, ny * c_t, -s_t])  # from the contact point to the centre
        dc = -R * n3  # contact point relative to the centre
        vc = v + w.cross(dc)
        vn0 = vc.dot(n3)
        if vn0 < 0.0:
            vt = vc - vn0 * n3
            vtn = vt.norm()
            th = ti.Vector([1.0, 0.0, 0.0])
            if vtn > 0.0:
                th = -vt / vtn
            vt0 = -vtn
            vtf = stronge_tangential(vt0, vn0, mu, e, prm[L.P_OMEGA_RATIO])
            vnf = -e * vn0
            dvn = vnf - vn0  # beta_n = 1
            dvt = (vtf - vt0) / 3.5  # beta_t = 7/2
            v = v + dvn * n3 + dvt * th
            w = w + 2.5 / R * dc.normalized().cross(dvt * th)
    else:
        ex = -nxy  # toward the cushion
        ez = ti.Vector([0.0, 0.0, 1.0])
        ey = ez.cross(ex)
        vx, vy = v.dot(ex), v.dot(ey)
        wx, wy, wz = w.dot(ex), w.dot(ey), w[2]
        if vx > 0.0:
            sx = vx * s_t + R * wy
            sy = -vy - R * wz * c_t + R * wx * s_t
            c = vx * c_t
            pze = (1.0 + e) * c * m  # normal impulse (B = 1/m)
            sn = ti.sqrt(sx * sx + sy * sy)
            pzs = sn * m / 3.5  # impulse that stops the slip (A = 7/(2m))
            px, py, pz = 0.0, 0.0, 0.0
            if pzs <= mu * pze:
                px = -pzs / sn * sx * s_t - pze * c_t if sn > 0.0 else -pze * c_t
                py = pzs / sn * sy if sn > 0.0 else 0.0
                pz = pzs / sn * sx * c_t - pze * s_t if sn > 0.0 else -pze * s_t
            else:
                ux, uy = sx / sn, sy / sn
                px = -mu * pze * ux * s_t - pze * c_t
                py = mu * pze * uy
                pz = mu * pze * ux * c_t - pze * s_t
            inertia = 0.4 * m * R * R
            vx += px / m
            vy += py / m
            wx += -R / inertia * py * s_t
            wy += R / inertia * (px * s_t - pz * c_t)
            wz += R / inertia * py * c_t
            v = vx * ex + vy * ey
            w = wx * ex + wy * ey + wz * ez
    v[2] = 0.0
    # Zeno guard (as for two balls): a ball whose spin drives it along a rail would otherwise
    # bounce off it every few nanoseconds; leave at no less than V_REBOUND_MIN.
    vn = v.dot(nxy)
    if vn < L.V_REBOUND_MIN:
        v += (L.V_REBOUND_MIN - vn) * nxy
    set_vw(bs, n, i, v, w)
