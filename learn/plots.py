"""Pictures of a run: the loss curves (the paper's Fig. 3) with a Kalman-filter trend and a
convergence estimate, and the action distributions of self-play (Fig. 4)."""

from __future__ import annotations

import json
import os

import numpy as np

from ninepool_ti import POCKET_IDS, make_table


def kalman_trend(y: np.ndarray, q: float = 1e-5, r: float | None = None):
    """Local-linear-trend Kalman filter (level, slope) over a noisy series (filterpy).

    Returns (level [n], slope [n]). ``r`` defaults to the series' variance of first
    differences (measurement noise); ``q`` scales the process noise relative to it."""
    from filterpy.kalman import KalmanFilter  # heavy (scipy): loaded only to draw

    y = np.asarray(y, dtype=float)
    n = len(y)
    if n == 0:
        return y, y
    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.F = np.array([[1.0, 1.0], [0.0, 1.0]])
    kf.H = np.array([[1.0, 0.0]])
    var = float(np.var(np.diff(y))) if n > 2 else 1.0
    var = var if var > 0 else 1e-12
    kf.R *= var if r is None else r
    kf.Q = np.array([[0.25, 0.5], [0.5, 1.0]]) * q * var
    kf.x = np.array([[y[0]], [0.0]])
    kf.P *= var * 10
    level, slope = np.zeros(n), np.zeros(n)
    for i, z in enumerate(y):
        kf.predict()
        kf.update(z)
        level[i], slope[i] = kf.x[0, 0], kf.x[1, 0]
    return level, slope


def convergence_step(level: np.ndarray, frac: float = 0.1):
    """First index after which the trend stays within ``frac`` of its total change from its
    final value (the median of its last tenth): where 90% of the decrease is done for good.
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


def _rows(path):
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [json.loads(x) for x in f if x.strip()]


def plot_losses(rows: list, path: str):
    import matplotlib  # heavy: loaded only to draw

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # heavy: loaded only to draw

    rows = [r for r in rows if "losses/loss_total" in r]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), dpi=110)
    info = {}
    if rows:
        x = np.array([r["updates"] for r in rows])
        for ax, keys in ((axes[0], ["loss_total"]), (axes[1], ["loss_q", "loss_pi"])):
            for k in keys:
                y = np.array([r[f"losses/{k}"] for r in rows])
                lvl, _ = kalman_trend(y)
                conv = convergence_step(lvl)
                ax.plot(
                    x,
                    y,
                    alpha=0.35,
                    label=f"l_{k.split('_')[1]}" if k != "loss_total" else "l_total",
                )
                ax.plot(x, lvl, lw=2, label=f"{k} trend (Kalman)")
                if conv is not None:
                    ax.axvline(x[conv], ls=":", c="grey")
                info[k] = {
                    "final_trend": float(lvl[-1]),
                    "converged_at_update": None if conv is None else int(x[conv]),
                }
            ax.set_xlabel("Adam steps")
            ax.legend(fontsize=7)
    axes[0].set_title("total loss (l_A + l_a) / 2")
    axes[1].set_title("components: Q loss l_A, micro loss l_a")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return info


def plot_actions(shots: list, path: str, table=None):
    """Fig. 4: pocket id, dpsi, V0, a, b, distance to the ball on, cue-ball heat map."""
    import matplotlib  # heavy: loaded only to draw

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # heavy: loaded only to draw

    table = table or make_table("9ft")
    fig, axes = plt.subplots(2, 4, figsize=(12, 5.5), dpi=100)
    ax = axes.ravel()
    if shots:
        pk = [s["pocket"] for s in shots]
        ax[0].bar(range(7), [pk.count(i) for i in range(6)] + [pk.count(-1)])
        ax[0].set_xticks(range(7), list(POCKET_IDS) + ["safe"])
        ax[0].set_title("pocket")
        for i, (k, t) in enumerate(
            (
                ("dpsi", "dpsi (deg)"),
                ("V0", "V0 (m/s)"),
                ("a", "a (R)"),
                ("b", "b (R)"),
                ("dist", "distance to ball on (m)"),
            )
        ):
            ax[i + 1].hist([s[k] for s in shots], bins=30)
            ax[i + 1].set_title(t)
        xy = np.array([s["cue"] for s in shots])
        h = ax[6].hist2d(xy[:, 0], xy[:, 1], bins=(10, 20), range=[[0, table.w], [0, table.l]])
        fig.colorbar(h[3], ax=ax[6])
        ax[6].set_aspect("equal")
        ax[6].set_title("cue ball before the shot")
        r = [s["reward"] for s in shots]
        ax[7].bar(["-1", "0", "1"], [r.count(-1.0), r.count(0.0), r.count(1.0)])
        ax[7].set_title("reward")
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
