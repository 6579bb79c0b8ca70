"""Plots of evaluation results (matplotlib, loaded only when a plot is drawn)."""

from __future__ import annotations

import numpy as np

from ninepool_ti.game.runout import wilson


def plot_hist(summaries: list, path: str, title: str | None = None):
    """The paper's Fig. 6: distribution of balls pocketed in a row, one bar group per agent.
    The legend (run-out rate, its 95% interval, games) sits below the axes, clear of the bars."""
    import matplotlib  # heavy: loaded only to draw

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # heavy: loaded only to draw

    k = len(summaries)
    fig, ax = plt.subplots(figsize=(7, 3.8 + 0.2 * k), dpi=120)
    w = 0.8 / max(k, 1)
    x = np.arange(10)
    for i, s in enumerate(summaries):
        h = np.asarray(s["consecutive_hist"], float)
        h = h / max(h.sum(), 1)
        lo, hi = s["run_out_ci95"]
        label = (
            f"{s['agent']} ({s['noise']}): run-out {s['run_out_rate']:.1%} "
            f"[{lo:.1%}, {hi:.1%}], n={s['games']}"
        )
        ax.bar(x + (i - (k - 1) / 2) * w, h, w, label=label)
    ax.set_xticks(x, [str(i) for i in range(9)] + ["run out"])
    ax.set_xlabel("object balls pocketed in a row after the break")
    ax.set_ylabel("share of games")
    ax.set_title(title or "Run-out protocol")
    return _legend_below_and_save(fig, ax, path, -0.2)


def continuation(run_out, pocketed) -> tuple:
    """Position play stage by stage, from the games one by one (``run_out`` [n] bool,
    ``pocketed`` [n]: object balls the player pocketed in a row after the break, the 9 of a
    run-out included): (reached[9], went_on[9]). A game reached stage k when it had k balls
    down with its rack still to play (it pocketed more than k, or exactly k and then missed
    or fouled), and went on when it pocketed more than k; a run-out that took p balls (an
    early 9 takes few) reaches stages 0..p-1 only. went_on[0] / reached[0] is the first shot
    after the break; later stages are shots the player's own previous shot left. Balls, not
    shots: a shot that pockets two balls passes two stages."""
    r = np.asarray(run_out, dtype=bool)
    p = np.asarray(pocketed)
    if r.ndim != 1 or p.shape != r.shape or p.dtype.kind not in "iu" or (p < 0).any():
        raise ValueError("continuation needs run_out [n] and pocketed [n] (whole numbers >= 0)")
    k = np.arange(9)[:, None]
    reached = ((p > k) | ((p == k) & ~r)).sum(1)
    return reached, (p > k).sum(1)


def plot_continuation(summaries: list, path: str, title: str | None = None):
    """Position play for each agent (summaries with the games' ``run_out`` and ``pocketed``,
    as compare_agents.py writes them): the share of games with k balls down in a row that
    went on (``continuation``), with 95% Wilson intervals; a stage reached by fewer than 20
    games is not drawn."""
    import matplotlib  # heavy: loaded only to draw

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # heavy: loaded only to draw

    k = len(summaries)
    fig, ax = plt.subplots(figsize=(7, 3.8 + 0.2 * k), dpi=120)
    for i, s in enumerate(summaries):
        reached, went_on = continuation(s["run_out"], s["pocketed"])
        x = np.arange(9) + (i - (k - 1) / 2) * 0.08
        keep = reached >= 20
        rate = np.where(keep, went_on / np.maximum(reached, 1), np.nan)
        ci = np.array([wilson(int(w), int(n)) for w, n in zip(went_on, reached)])
        err = np.abs(ci.T - rate)
        lo, hi = s["run_out_ci95"]
        label = (
            f"{s['agent']}: run-out {s['run_out_rate']:.1%} [{lo:.1%}, {hi:.1%}], n={s['games']}"
        )
        ax.errorbar(
            x[keep], rate[keep], yerr=err[:, keep], marker="o", ms=4, capsize=2, label=label
        )
    ax.set_xticks(np.arange(9), ["0\n(after the break)"] + [str(i) for i in range(1, 9)])
    ax.set_xlabel("object balls pocketed in a row so far")
    ax.set_ylabel("share that pocketed another")
    ax.set_xlim(-0.5, 8.5)  # every stage in place, drawn or not
    ax.set_ylim(None, 1.0)
    ax.grid(axis="y", alpha=0.3)
    ax.set_title(title or "Position play: how often a run goes on, stage by stage")
    return _legend_below_and_save(fig, ax, path, -0.22)


def _legend_below_and_save(fig, ax, path: str, below: float) -> str:
    """The legend under the axes (no bar or point can hide under it), then the file."""
    import matplotlib.pyplot as plt  # heavy: loaded only to draw

    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, below), frameon=False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
