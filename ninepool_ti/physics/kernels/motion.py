"""Analytic ball motion between events.

Leckie & Greenspan, "An event-based pool physics simulator" (2006), §2; the same laws as
pooltool's ``evolve``. With k the table normal and u the contact-point slip velocity
u = v + R k x w, a sliding ball decelerates at u_s g along u-hat while its spin changes at
(5 u_s g / 2R) k x u-hat, so |u| falls at 7/2 u_s g and rolling starts after 2|u| / (7 u_s g).
A rolling ball decelerates at u_r g along v-hat and stops after |v| / (u_r g). The z-spin decays
at 5 u_sp g / (2R) in every state (pooltool's spinning model).
"""

import taichi as ti

from ninepool_ti.physics.kernels import layout as L


@ti.func
def slip(bs: ti.template(), n, i, R):
    """Contact-point slip velocity (ux, uy) of ball i: v + R k x w."""
    return ti.Vector([bs[n, i, 2] - R * bs[n, i, 5], bs[n, i, 3] + R * bs[n, i, 4]])


@ti.func
def accel(bs: ti.template(), bi: ti.template(), n, i, prm: ti.template()):
    """Acceleration vector of ball i's centre in its current motion state (m/s^2)."""
    R, g = prm[L.P_R], prm[L.P_G]
    a = ti.Vector([0.0, 0.0])
    st = bi[n, i, 0]
    if st == L.SLIDING:
        u = slip(bs, n, i, R)
        un = u.norm()
        if un > 0.0:
            a = -prm[L.P_US] * g * u / un
    elif st == L.ROLLING:
        v = ti.Vector([bs[n, i, 2], bs[n, i, 3]])
        vn = v.norm()
        if vn > 0.0:
            a = -prm[L.P_UR] * g * v / vn
    return a


@ti.func
def transition_dt(bs: ti.template(), bi: ti.template(), n, i, prm: ti.template()):
    """Time until ball i's motion state next changes (L.INF if never)."""
    R, g = prm[L.P_R], prm[L.P_G]
    st = bi[n, i, 0]
    dt = L.INF
    if st == L.SLIDING:
        dt = 2.0 * slip(bs, n, i, R).norm() / (7.0 * prm[L.P_US] * g)
    elif st == L.ROLLING:
        dt = ti.Vector([bs[n, i, 2], bs[n, i, 3]]).norm() / (prm[L.P_UR] * g)
    elif st == L.SPINNING:
        dt = ti.abs(bs[n, i, 6]) / (2.5 * prm[L.P_USP] * g / R)
    return dt


@ti.func
def evolve(bs: ti.template(), bi: ti.template(), n, i, dt, prm: ti.template()):
    """Advance ball i of shot n by dt seconds along its analytic path (in place)."""
    R, g = prm[L.P_R], prm[L.P_G]
    st = bi[n, i, 0]
    if st == L.SLIDING or st == L.ROLLING or st == L.SPINNING:
        # The z-spin decays linearly whatever the translation does.
        wz = bs[n, i, 6]
        dwz = 2.5 * prm[L.P_USP] * g / R * dt
        if ti.abs(wz) <= dwz:
            bs[n, i, 6] = 0.0
        else:
            bs[n, i, 6] = wz - dwz * ti.math.sign(wz)
    if st == L.SLIDING:
        u = slip(bs, n, i, R)
        un = u.norm()
        if un > 0.0:
            uh = u / un
            # Never integrate past the end of sliding (guards rounding at the event time).
            t = ti.min(dt, 2.0 * un / (7.0 * prm[L.P_US] * g))
            mg = prm[L.P_US] * g
            bs[n, i, 0] += bs[n, i, 2] * t - 0.5 * mg * t * t * uh[0]
            bs[n, i, 1] += bs[n, i, 3] * t - 0.5 * mg * t * t * uh[1]
            bs[n, i, 2] -= mg * t * uh[0]
            bs[n, i, 3] -= mg * t * uh[1]
            c = 2.5 * mg / R * t
            bs[n, i, 4] += -c * uh[1]
            bs[n, i, 5] += c * uh[0]
            if t < dt:
                bs[n, i, 0] += bs[n, i, 2] * (dt - t)
                bs[n, i, 1] += bs[n, i, 3] * (dt - t)
        else:
            bs[n, i, 0] += bs[n, i, 2] * dt
            bs[n, i, 1] += bs[n, i, 3] * dt
    elif st == L.ROLLING:
        vx, vy = bs[n, i, 2], bs[n, i, 3]
        vn = ti.sqrt(vx * vx + vy * vy)
        if vn > 0.0:
            mg = prm[L.P_UR] * g
            t = ti.min(dt, vn / mg)
            ux, uy = vx / vn, vy / vn
            bs[n, i, 0] += vx * t - 0.5 * mg * t * t * ux
            bs[n, i, 1] += vy * t - 0.5 * mg * t * t * uy
            vx -= mg * t * ux
            vy -= mg * t * uy
            bs[n, i, 2] = vx
            bs[n, i, 3] = vy
            # Rolling without slip: w_perp = k x v / R.
            bs[n, i, 4] = -vy / R
            bs[n, i, 5] = vx / R
