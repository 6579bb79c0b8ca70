"""Pictures of a run: the loss curves (the paper's Fig. 3) with a Kalman-smoothed trend and a
convergence estimate, and the action distributions of self-play (Fig. 4).

The trend is a local linear trend model (level and slope, each a random walk) whose three
noise variances are fitted to each loss series by maximum likelihood, then smoothed with the
Rauch-Tung-Striebel smoother (Durbin & Koopman, "Time Series Analysis by State Space
Methods", 2nd ed. 2012, S3.2.1 and S4.4), filterpy's KalmanFilter and rts_smoother. A fixed,
tiny slope noise (the earlier choice) made the trend a near straight line that kept falling
after the loss had levelled off, below every sample; fitted noise lets the slope change as
fast as the data show it does."""

from __future__ import annotations

import json
import os

import numpy as np

from ninepool_ti import POCKET_IDS, make_table

# Grid of noise ratios tried by the maximum-likelihood fit (variances over the observation
# variance): level noise q_level (0 = a smooth trend) and slope noise q_slope.
Q_LEVEL_GRID = np.concatenate([[0.0], np.logspace(-5, 1, 13)])
Q_SLOPE_GRID = np.logspace(-8, 0, 17)
DIFFUSE = 1e7  # prior variance of the first level and slope, in observation variances


def _llt_filter(z: np.ndarray, q_level, q_slope):
    """Kalman filter of the local linear trend model (Durbin & Koopman 2012, S3.2.1)

        z_t = mu_t + eps_t,  mu_{t+1} = mu_t + nu_t + xi_t,  nu_{t+1} = nu_t + zeta_t,

    with Var(xi) = q_level s2 and Var(zeta) = q_slope s2 for an observation variance s2,
    run for G candidate pairs at once (``q_level``, ``q_slope`` [G]) in units of s2, from a
    nearly diffuse start. NaN observations are missing (no update).

    Returns the concentrated log-likelihood [G] (s2 replaced by its estimate, the first two
    innovations left out: D&K S2.10, S7.2) and the estimate of s2 [G]: the likelihood of all
    candidates in one vectorised pass (the trend itself is then filtered and smoothed with
    filterpy's KalmanFilter and RTS smoother)."""
    q_level = np.atleast_1d(np.asarray(q_level, dtype=float))
    q_slope = np.atleast_1d(np.asarray(q_slope, dtype=float))
    g = len(q_level)
    first = np.flatnonzero(np.isfinite(z))[0]
    a0, a1 = np.full(g, z[first]), np.zeros(g)  # predicted level, slope
    p11, p12, p22 = np.full(g, DIFFUSE), np.zeros(g), np.full(g, DIFFUSE)
    ssq, logdet, used = np.zeros(g), np.zeros(g), 0
    n = len(z)
    for t in range(n):
        if np.isfinite(z[t]):
            f = p11 + 1.0
            v = z[t] - a0
            k0, k1 = p11 / f, p12 / f
            a0, a1 = a0 + k0 * v, a1 + k1 * v
            p11, p12, p22 = p11 - k0 * p11, p12 - k0 * p12, p22 - k1 * p12
            used += 1
            if used > 2:
                ssq += v * v / f
                logdet += np.log(f)
        a0 = a0 + a1
        p11, p12, p22 = p11 + 2 * p12 + p22 + q_level, p12 + p22, p22 + q_slope
    m = max(used - 2, 1)
    s2 = np.maximum(ssq / m, 1e-300)
    loglik = -0.5 * (m * np.log(s2) + logdet)
    return loglik, s2


def trend_noise(y: np.ndarray) -> tuple:
    """The local linear trend's noise fitted to ``y`` by maximum likelihood over a grid of
    ratios: (observation variance, level variance, slope variance), in y's units squared."""
    y = np.asarray(y, dtype=float)
    scale = float(np.nanstd(y)) or 1.0
    z = (y - np.nanmean(y)) / scale
    ql, qs = (g.ravel() for g in np.meshgrid(Q_LEVEL_GRID, Q_SLOPE_GRID))
    loglik, s2 = _llt_filter(z, ql, qs)
    best = int(np.argmax(loglik))
    s2 = float(s2[best]) * scale**2
    return s2, float(ql[best]) * s2, float(qs[best]) * s2


def kalman_trend(y: np.ndarray):
    """The trend of a noisy series: level [n] and slope [n] (per sample) of a local linear
    trend model whose noise is fitted to the series (``trend_noise``), smoothed over the
    whole series (Rauch-Tung-Striebel), so the level follows the data without lag or bias;
    its last value is the filtered estimate at the end. NaN samples are treated as missing.
    A series with fewer than 3 finite samples or no variation is its own trend."""
    y = np.asarray(y, dtype=float)
    n = len(y)
    finite = np.isfinite(y)
    if finite.sum() < 3 or np.nanmax(y) == np.nanmin(y):
        return y.copy(), np.zeros(n)
    s2, v_level, v_slope = trend_noise(y)
    scale = float(np.nanstd(y))
    mid = float(np.nanmean(y))
    z = (y - mid) / scale
    from filterpy.kalman import KalmanFilter  # heavy: only when a run is plotted

    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.F = np.array([[1.0, 1.0], [0.0, 1.0]])
    kf.H = np.array([[1.0, 0.0]])
    kf.R = np.array([[1.0]])
    kf.Q = np.diag([v_level / s2, v_slope / s2])
    kf.x = np.array([[z[np.flatnonzero(finite)[0]]], [0.0]])
    kf.P = np.eye(2) * DIFFUSE
    zs = [None if not np.isfinite(v) else np.array([[v]]) for v in z]  # None: missing
    means, covs, _, _ = kf.batch_filter(zs)
    smoothed, _, _, _ = kf.rts_smoother(means, covs)
    return mid + scale * smoothed[:, 0, 0], scale * smoothed[:, 1, 0]


def convergence_step(level: np.ndarray, frac: float = 0.1):
    """First index after which the trend stays within ``frac`` of its total change from its
    final value (the median of its last tenth): where 90% of the change is done for good.
    None for a series too short to tell."""
    level = np.asarray(level, dtype=float)
    n = len(level)
    if n < 10:
        return None
    end = float(np.median(level[-max(n // 10, 1) :]))
    drop = abs(level[0] - end)
    if drop == 0:
        return 0
    inside = np.abs(level - end) <= frac * drop
    outside = np.nonzero(~inside)[0]
    return 0 if len(outside) == 0 else int(outside[-1]) + 1 if outside[-1] + 1 < n else None


def changed(y: np.ndarray, frac: float = 0.1, t_min: float = 2.0) -> bool:
    """Whether series ``y`` changed beyond its noise: Welch's t between the means of its first
    and last ``frac`` (at least 3 finite samples each) is at least ``t_min``. A loss that only
    scatters about one level has no "90% of its change" to mark."""
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    k = max(int(len(y) * frac), 3)
    if len(y) < 2 * k:
        return False
    a, b = y[:k], y[-k:]
    se = np.sqrt(a.var(ddof=1) / k + b.var(ddof=1) / k)
    diff = abs(a.mean() - b.mean())
    return bool(diff > 0 and (se == 0 or diff / se >= t_min))


def _rows(path):
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [json.loads(x) for x in f if x.strip()]


# One notation for the losses, as in learner.py: l = (l_A + l_a) / 2.
LOSS_NAMES = {"loss_total": "l", "loss_q": "l_A", "loss_pi": "l_a"}
LOSS_COLOURS = {"loss_total": "C0", "loss_q": "C1", "loss_pi": "C2"}


SETTLED_BY = 0.75  # a trend has settled when 90% of its change was done in this share of a run


def drift(level: np.ndarray) -> str:
    """How an unsettled trend moves, in words: "still rising (falling) at the end" where its
    last quarter goes the way the whole does, else "fell (rose), then rising (falling) at the
    end" (a trend that turned: its overall direction alone would misstate its end). ``level``:
    at least two values (``plot_losses`` calls it on losses that ``changed``)."""
    n = len(level)
    if n < 2:
        raise ValueError(f"a trend needs at least two values, got {n}")
    whole = "rising" if level[-1] > level[0] else "falling"
    end = "rising" if level[-1] > level[min(int(SETTLED_BY * n), n - 1)] else "falling"
    if end == whole:
        return f"still {end} at the end"
    return f"{'rose' if whole == 'rising' else 'fell'}, then {end} at the end"


def plot_losses(rows: list, path: str):
    """Fig. 3: each loss per iteration (faint), its Kalman trend and, where the trend has
    settled, a dotted line at the step where 90% of its change was done (``convergence_step``).
    The line is drawn only where the loss changed beyond its noise (``changed``) and that step
    falls in the first ``SETTLED_BY`` of the run; otherwise the legend says which: "no change
    beyond its noise", or how a trend that drifts to the last step moves (``drift``: its 90%
    mark would sit near the end of any steady drift). Returns {loss key:
    {"final_trend", "changed", "settled", "converged_at_update"}}."""
    import matplotlib  # heavy: loaded only to draw

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # heavy: loaded only to draw

    rows = [r for r in rows if "losses/loss_total" in r]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.0), dpi=110)
    info = {}
    if rows:
        x = np.array([r["updates"] for r in rows])
        for ax, keys in ((axes[0], ["loss_total"]), (axes[1], ["loss_q", "loss_pi"])):
            for k in keys:
                name, colour = LOSS_NAMES[k], LOSS_COLOURS[k]
                y = np.array([r[f"losses/{k}"] for r in rows], dtype=float)
                lvl, _ = kalman_trend(y)
                moved = changed(y)
                conv = convergence_step(lvl) if moved else None
                settled = conv is not None and conv < SETTLED_BY * len(y)
                ax.plot(x, y, color=colour, alpha=0.35, lw=1, label=f"{name} per iteration")
                ax.plot(x, lvl, color=colour, lw=2, label=f"{name} trend (Kalman)")
                if not moved:  # a legend entry only: no line to mislead
                    ax.plot([], [], " ", label=f"{name}: no change beyond its noise")
                elif not settled:
                    ax.plot([], [], " ", label=f"{name}: {drift(lvl)}")
                    conv = None
                else:
                    ax.axvline(
                        x[conv],
                        ls=":",
                        c=colour,
                        label=f"{name}: 90% of its change done at step {int(x[conv])}",
                    )
                info[k] = {
                    "final_trend": float(lvl[-1]),
                    "changed": moved,
                    "settled": settled,
                    "converged_at_update": None if conv is None else int(x[conv]),
                }
            ax.set_xlabel("Adam steps")
            ax.set_ylabel("loss")
            ax.legend(fontsize=7, loc="best")
    axes[0].set_title("total loss l = (l_A + l_a) / 2")
    axes[1].set_title("Q loss l_A and micro loss l_a")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return info


def plot_actions(shots: list, path: str, table=None):
    """Fig. 4: counts of self-play shots by pocket, dpsi, V0, a, b, distance to the ball on,
    where the cue ball stood (a heat map of the table, foot rail at the top) and reward."""
    import matplotlib  # heavy: loaded only to draw

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # heavy: loaded only to draw
    from matplotlib.ticker import MaxNLocator  # heavy: loaded only to draw

    table = table or make_table("9ft")
    fig, axes = plt.subplots(2, 4, figsize=(13, 6.2), dpi=100)
    ax = axes.ravel()
    if shots:
        pk = [s["pocket"] for s in shots]
        ax[0].bar(range(7), [pk.count(i) for i in range(6)] + [pk.count(-1)])
        ax[0].set_xticks(range(7), list(POCKET_IDS) + ["safe"])
        ax[0].set_xlabel("pocket of the macro (safe: none)")
        ax[0].set_title("pocket")
        for i, (k, t, unit) in enumerate(
            (
                ("dpsi", "aim correction dpsi", "dpsi (deg)"),
                ("V0", "cue speed V0", "V0 (m/s)"),
                ("a", "side offset a", "a (ball radii, + left)"),
                ("b", "height offset b", "b (ball radii, + top)"),
                ("dist", "distance to the ball on", "distance (m)"),
            )
        ):
            ax[i + 1].hist([s[k] for s in shots], bins=30)
            ax[i + 1].set_title(t)
            ax[i + 1].set_xlabel(unit)
        xy = np.array([s["cue"] for s in shots])
        h = ax[6].hist2d(xy[:, 0], xy[:, 1], bins=(10, 20), range=[[0, table.w], [0, table.l]])
        cb = fig.colorbar(h[3], ax=ax[6], ticks=MaxNLocator(integer=True))
        cb.set_label("shots")
        ax[6].set_aspect("equal")
        ax[6].set_title("cue ball before the shot")
        ax[6].set_xlabel("x (m)")
        ax[6].set_ylabel("y (m, foot rail at the top)")
        r = [s["reward"] for s in shots]
        ax[7].bar(["-1", "0", "1"], [r.count(-1.0), r.count(0.0), r.count(1.0)])
        ax[7].set_title("reward")
        ax[7].set_xlabel("reward (-1 miss or foul, 0 pot, 1 the 9)")
        for a in ax[[0, 1, 2, 3, 4, 5, 7]]:
            a.set_ylabel("shots")
            a.yaxis.set_major_locator(MaxNLocator(integer=True))
    fig.suptitle(f"self-play actions ({len(shots)} shots)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_run(run_dir: str) -> dict:
    rows = _rows(os.path.join(run_dir, "metrics.jsonl"))
    shots = _rows(os.path.join(run_dir, "shots.jsonl"))
    info = plot_losses(rows, os.path.join(run_dir, "losses.png"))
    plot_actions(shots, os.path.join(run_dir, "actions.png"))
    return {"losses": info, "files": ["losses.png", "actions.png"]}
