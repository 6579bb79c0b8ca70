"""The event-loop kernel: one thread simulates one shot from the strike until every ball rests.

Each iteration (1) re-scans the balls the last event touched, (2) takes the earliest cached
event, (3) advances every ball to it along its analytic path, (4) resolves it. Cached times are
absolute, so advancing untouched balls leaves their entries valid. Ties go to the lowest index
(transitions, then cushions/pockets, then pairs), which keeps results bit-identical whatever the
batch or thread count.
"""

import taichi as ti

from ninepool_ti.physics.kernels import layout as L
from ninepool_ti.physics.kernels.events import frame_at, jaw_at, lin_at, pair_index, scan_ball
from ninepool_ti.physics.kernels.motion import evolve
from ninepool_ti.physics.kernels.resolve import ball_ball, classify, cushion, strike


@ti.func
def _record(
    bs: ti.template(),
    bi: ti.template(),
    tr_t: ti.template(),
    tr_s: ti.template(),
    tr_e: ti.template(),
    n,
    t,
    kind,
    i,
    j,
):
    k = bi[n, L.NB, L.S_TRACED]
    if k < tr_t.shape[1]:
        tr_t[n, k] = t
        tr_e[n, k, 0] = kind
        tr_e[n, k, 1] = i
        tr_e[n, k, 2] = j
        for b in range(L.NB):
            for c in ti.static(range(7)):
                tr_s[n, k, b, c] = bs[n, b, c]
            tr_s[n, k, b, 7] = bi[n, b, 0] * 1.0
    bi[n, L.NB, L.S_TRACED] = k + 1


@ti.kernel
def simulate_kernel(
    pt: ti.types.ndarray(),  # [N, PT_SIZE] pair times (work), outputs F_*, input row I_*
    prm: ti.types.ndarray(),  # env: physics parameters, then the table (layout.E_*)
    bs: ti.types.ndarray(),  # [N, 10, BS_SIZE] work: x, y, vx, vy, wx, wy, wz, -, event times
    bi: ti.types.ndarray(),  # [N, 12, BI_SIZE] i32 work: state, rescan flag, env kind, env id;
    #                           out: state, pocket, cushion hits, hits after contact; row 10
    #                           out: events, first ball hit, truncated, ball-ball count, trace
    #                           events recorded (may exceed M: overflow)  (layout.py, BS_T...)
    tr_t: ti.types.ndarray(),  # [N, M] trace: event times
    tr_s: ti.types.ndarray(),  # [N, M, 10, 8] trace: ball states after each event
    tr_e: ti.types.ndarray(),  # [N, M, 3] i32 trace: event kind, ball, other
    trace: ti.i32,
    stride: ti.i32,  # loop iterations per shot, only the first works (runtime.task_stride)
    spread: ti.i64,  # the k-th shot worked on is k * spread mod N: coprime to N, or two threads
    #                  would work one shot's rows at once (runtime.task_spread)
    serial: ti.template(),  # run on the calling thread (runtime.serial_launch says when)
):
    ti.loop_config(serialize=serial)
    for j in range(pt.shape[0] * stride):
        if j % stride != 0:
            continue
        n = ti.cast((ti.cast(j // stride, ti.i64) * spread) % pt.shape[0], ti.i32)
        max_events = ti.cast(prm[L.P_MAX_EVENTS], ti.i32)
        for b in range(L.NB):
            bs[n, b, 0] = pt[n, L.PT_IN + L.I_XY + 2 * b]
            bs[n, b, 1] = pt[n, L.PT_IN + L.I_XY + 2 * b + 1]
            for c in range(2, 8):
                bs[n, b, c] = 0.0
            bi[n, b, 0] = L.STATIONARY if pt[n, L.PT_IN + L.I_ON + b] > 0.5 else L.POCKETED
            bi[n, b, 1] = 1
            bi[n, b, L.BI_OUT + 1] = -1
            bi[n, b, L.BI_OUT + 2] = 0
            bi[n, b, L.BI_OUT + 3] = 0
            pt[n, L.PT_OUT + b] = -1.0
        for p in range(L.NPAIRS):
            pt[n, p] = L.INF
        bi[n, L.NB, 0] = 0
        bi[n, L.NB, 1] = -1
        bi[n, L.NB, 2] = 0
        bi[n, L.NB, 3] = 0
        pt[n, L.PT_OUT + L.F_TOTAL] = 0.0
        pt[n, L.PT_OUT + L.F_FIRST_HIT] = -1.0
        bi[n, L.NB, L.S_TRACED] = 0
        t = 0.0
        if pt[n, L.PT_IN + L.I_ON] > 0.5:
            strike(
                bs,
                n,
                pt[n, L.PT_IN + L.I_ACT],
                pt[n, L.PT_IN + L.I_ACT + 1],
                pt[n, L.PT_IN + L.I_ACT + 2],
                pt[n, L.PT_IN + L.I_ACT + 3],
                pt[n, L.PT_IN + L.I_ACT + 4],
                prm,
            )
            classify(bs, bi, n, 0, prm)
        if trace != 0:
            _record(bs, bi, tr_t, tr_s, tr_e, n, 0.0, L.EV_STRIKE, 0, -1)
        events = 0
        contact = 0  # the cue ball has touched an object ball
        while True:
            for b in range(L.NB):
                if bi[n, b, 1] == 1:
                    scan_ball(bs, bi, pt, n, b, t, prm)
            for b in range(L.NB):
                bi[n, b, 1] = 0
            # Earliest cached event.
            tmin = L.INF
            kind = L.EV_NONE
            ei, ej = -1, -1
            for b in range(L.NB):
                if bs[n, b, L.BS_T] < tmin:
                    tmin, kind, ei = bs[n, b, L.BS_T], L.EV_TRANSITION, b
            for b in range(L.NB):
                if bs[n, b, L.BS_ENV] < tmin:
                    tmin, ei = bs[n, b, L.BS_ENV], b
                    kind = L.EV_LINEAR_CUSHION + bi[n, b, 2]
            for a in range(L.NB):
                for b in range(a + 1, L.NB):
                    tp = pt[n, pair_index(a, b)]
                    if tp < tmin:
                        tmin, kind, ei, ej = tp, L.EV_BALL_BALL, a, b
            if kind == L.EV_NONE or events >= max_events:
                if kind != L.EV_NONE:
                    bi[n, L.NB, 2] = 1
                break
            tmin = ti.max(tmin, t)
            dt = tmin - t
            for b in range(L.NB):
                evolve(bs, bi, n, b, dt, prm)
            t = tmin
            events += 1
            if kind == L.EV_TRANSITION:
                st = bi[n, ei, 0]
                if st == L.SLIDING:
                    # Sliding ends exactly in rolling: snap the spin to the rolling condition.
                    R = prm[L.P_R]
                    bs[n, ei, 4] = -bs[n, ei, 3] / R
                    bs[n, ei, 5] = bs[n, ei, 2] / R
                elif st == L.ROLLING:
                    for c in ti.static(range(2, 6)):
                        bs[n, ei, c] = 0.0
                else:
                    bs[n, ei, 6] = 0.0
                classify(bs, bi, n, ei, prm)
                bi[n, ei, 1] = 1
            elif kind == L.EV_BALL_BALL:
                if ei == 0 and contact == 0:
                    contact = 1
                    bi[n, L.NB, 1] = ej
                    pt[n, L.PT_OUT + L.F_FIRST_HIT] = t
                ball_ball(bs, n, ei, ej, prm)
                classify(bs, bi, n, ei, prm)
                classify(bs, bi, n, ej, prm)
                bi[n, ei, 1] = 1
                bi[n, ej, 1] = 1
                bi[n, L.NB, 3] += 1
            elif kind == L.EV_POCKET:
                q = bi[n, ei, 3]
                bi[n, ei, 0] = L.POCKETED
                bi[n, ei, L.BI_OUT + 1] = q
                pt[n, L.PT_OUT + ei] = t
                for c in ti.static(range(2, 7)):
                    bs[n, ei, c] = 0.0
                bi[n, ei, 1] = 1
            else:
                q = bi[n, ei, 3]
                nx, ny, rj = 0.0, 0.0, 0.0
                if kind == L.EV_LINEAR_CUSHION:
                    x1, y1 = lin_at(prm, q, 0), lin_at(prm, q, 1)
                    nx, ny = -frame_at(prm, q, 1), frame_at(prm, q, 0)
                    if nx * (bs[n, ei, 0] - x1) + ny * (bs[n, ei, 1] - y1) < 0.0:
                        nx, ny = -nx, -ny
                else:
                    dx = bs[n, ei, 0] - jaw_at(prm, q, 0)
                    dy = bs[n, ei, 1] - jaw_at(prm, q, 1)
                    ln = ti.sqrt(dx * dx + dy * dy)
                    nx, ny = dx / ln, dy / ln
                    rj = jaw_at(prm, q, 2)
                cushion(bs, n, ei, nx, ny, rj, prm)
                classify(bs, bi, n, ei, prm)
                bi[n, ei, 1] = 1
                bi[n, ei, L.BI_OUT + 2] += 1
                if contact == 1:
                    bi[n, ei, L.BI_OUT + 3] += 1
            if trace != 0:
                _record(bs, bi, tr_t, tr_s, tr_e, n, t, kind, ei, ej)
        bi[n, L.NB, 0] = events
        pt[n, L.PT_OUT + L.F_TOTAL] = t
        for b in range(L.NB):
            bi[n, b, L.BI_OUT + 0] = bi[n, b, 0]
