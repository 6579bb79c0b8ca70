"""Plots of evaluation results (matplotlib, loaded only when a plot is drawn)."""

from __future__ import annotations

import numpy as np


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
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), frameon=False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
