"""The run-out histogram (Fig. 6, ninepool_ti.io.plots): drawn, and its legend clear of the bars."""

import cv2
import numpy as np

from ninepool_ti.io.plots import plot_hist

C0 = np.array([180, 119, 31])  # matplotlib's first colour (#1f77b4) in BGR


def summary(hist, agent="mcts"):
    games = sum(hist)
    return {
        "agent": agent,
        "noise": "none",
        "games": games,
        "consecutive_hist": hist,
        "run_out_rate": hist[-1] / games,
        "run_out_ci95": [0.9, 1.0],
    }


def test_histogram_is_drawn_and_its_legend_is_below_the_axes(tmp_path):
    """No bar can hide under the legend: its colour swatch lies below every bar's foot, and
    the run-out bar comes out as one whole rectangle."""
    path = plot_hist([summary([30, 2, 2, 2, 2, 20, 2, 2, 2, 30])], str(tmp_path / "h.png"))
    img = cv2.imread(path)
    assert img is not None and img.shape == (480, 840, 3)
    blue = (np.abs(img.astype(int) - C0).max(-1) < 8).astype(np.uint8)
    n, _, stats, _ = cv2.connectedComponentsWithStats(blue)
    parts = sorted(stats[1:].tolist(), key=lambda s: s[0])  # x, y, w, h, area; left to right
    swatch = min(parts, key=lambda s: s[3])
    bars = [s for s in parts if s is not swatch]
    assert len(bars) == 10
    assert swatch[1] > max(y + h for _, y, _, h, _ in bars)
    x, y, w, h, area = bars[-1]  # the rightmost bin: "run out"
    assert h > 0.5 * img.shape[0] and area == w * h


def test_histogram_of_two_agents(tmp_path):
    path = plot_hist(
        [summary([5, 3, 2, 1, 1, 0, 0, 0, 0, 8]), summary([1] * 10, agent="greedy")],
        str(tmp_path / "h2.png"),
        title="two agents",
    )
    img = cv2.imread(path).astype(int)
    assert img.shape == (504, 840, 3)
    assert ((img.max(-1) - img.min(-1)) > 60).mean() > 0.02  # bars in two colours
