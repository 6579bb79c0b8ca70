"""Ball paths from a trace, on the host (numpy): for pictures and replays.

Between two events each ball follows the same analytic law as the kernel
(physics/kernels/motion.py); here it is evaluated at many times at once.
"""

from __future__ import annotations

import numpy as np

from ninepool_ti.physics.kernels import layout as L
from ninepool_ti.physics.params import DEFAULT, PhysicsParams


def position_at(state: np.ndarray, dt: np.ndarray, params: PhysicsParams = DEFAULT) -> np.ndarray:
    """Centre [K, 2] of a ball with trace state ``state`` [8] after times ``dt`` [K] (s)."""
    b = params.ball
    dt = np.asarray(dt, dtype=np.float64)
    r = state[:2]
    v = state[2:4]
    st = int(round(state[7]))
    if st == L.SLIDING:
        u = np.array([v[0] - b.R * state[5], v[1] + b.R * state[4]])
        un = np.hypot(*u)
        if un == 0:
            return r + np.outer(dt, v)
        uh = u / un
        ts = 2 * un / (7 * b.u_s * b.g)
        t = np.minimum(dt, ts)[:, None]
        p = r + v * t - 0.5 * b.u_s * b.g * t * t * uh
        # After sliding ends (only past the next event, for safety) keep rolling straight.
        vs = v - b.u_s * b.g * ts * uh
        return p + np.maximum(dt - ts, 0)[:, None] * vs
    if st == L.ROLLING:
        vn = np.hypot(*v)
        if vn == 0:
            return np.repeat(r[None], len(dt), 0)
        t = np.minimum(dt, vn / (b.u_r * b.g))[:, None]
        return r + v * t - 0.5 * b.u_r * b.g * t * t * v / vn
    return np.repeat(r[None], len(dt), 0)


def paths(trace, n: int, params: PhysicsParams = DEFAULT, step: float = 0.01) -> list:
    """Per ball, the [K, 2] polyline of shot ``n``'s path, sampled every ``step`` seconds."""
    k_len = int(trace.length[n])
    times = trace.times[n, :k_len]
    states = trace.states[n, :k_len]
    out = []
    for b in range(L.NB):
        pts = []
        for k in range(k_len):
            s = states[k, b]
            if int(round(s[7])) == L.POCKETED and (k == 0 or states[k - 1, b, 7] == L.POCKETED):
                continue
            t_end = times[k + 1] if k + 1 < k_len else times[k]
            span = max(t_end - times[k], 0.0)
            m = max(int(np.ceil(span / step)), 1)
            pts.append(position_at(s, np.linspace(0, span, m + 1), params))
        out.append(np.concatenate(pts) if pts else np.zeros((0, 2)))
    return out
