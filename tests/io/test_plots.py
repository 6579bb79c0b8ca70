"""The run-out histogram (Fig. 6, ninepool_ti.io.plots): drawn, and its legend clear of the bars."""

import cv2
import numpy as np
import pytest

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


def test_continuation_counts_the_games_that_reached_each_stage_and_went_on():
    """Against the definition game by game: a game is at stage k when it had k balls down
    with its rack still to play, and goes on when it pocketed another; a run-out of p balls
    (an early 9) is at stages 0..p-1 only, not at the later stages it never saw."""
    from ninepool_ti.io.plots import continuation

    rng = np.random.default_rng(3)
    run_out = rng.random(500) < 0.3
    pocketed = rng.integers(0, 10, 500)
    pocketed[run_out] = np.maximum(pocketed[run_out], 1)  # a run-out pockets the 9 at least
    reached, went_on = continuation(run_out.tolist(), pocketed.tolist())
    at = [
        [g for g in range(500) if k < pocketed[g] or (k == pocketed[g] and not run_out[g])]
        for k in range(9)
    ]
    assert reached.tolist() == [len(a) for a in at]
    assert went_on.tolist() == [sum(pocketed[g] > k for g in a) for k, a in enumerate(at)]
    # Two run-outs, of 2 balls (an early 9) and of 9: stage 2 and later see only the second.
    reached, went_on = continuation([True, True], [2, 9])
    assert reached.tolist() == [2, 2, 1, 1, 1, 1, 1, 1, 1] and (went_on == reached).all()
    with pytest.raises(ValueError, match="whole numbers"):
        continuation([True], [1.5])


def _games(counts, runouts):
    """Per-game rows: counts[k] games that pocketed k balls and missed, then ``runouts``
    run-outs of 9 balls."""
    pocketed = [k for k, c in enumerate(counts) for _ in range(c)] + [9] * runouts
    run_out = [False] * sum(counts) + [True] * runouts
    return pocketed, run_out


def _blue_plot(img):
    """The blue pixels of the plot area: the legend (the lowest blue component) cut off."""
    blue = (np.abs(img.astype(int) - C0).max(-1) < 8).astype(np.uint8)
    n, _, stats, _ = cv2.connectedComponentsWithStats(blue)
    legend_top = max(stats[i, cv2.CC_STAT_TOP] for i in range(1, n))
    return blue[: legend_top - 5].astype(bool)


def test_continuation_plot_draws_each_stage_at_its_rate_and_leaves_out_thin_stages(tmp_path):
    """Half the games go on at every stage: the points lie on one level line; the last
    stage, reached by 16 games, is not drawn, and with 100x the games it is, with narrower
    intervals."""
    from ninepool_ti.io.plots import plot_continuation

    def halves(scale):
        # 2^(11-k) games stop at k balls, 8 run out: 2^(12-k) reach stage k, half go on.
        counts = [scale * 2 ** (11 - k) for k in range(9)]
        pocketed, run_out = _games(counts, 8 * scale)
        hist = counts + [8 * scale]
        return dict(summary(hist), pocketed=pocketed, run_out=run_out)

    few = _blue_plot(cv2.imread(plot_continuation([halves(1)], str(tmp_path / "c.png"))))
    many = _blue_plot(cv2.imread(plot_continuation([halves(100)], str(tmp_path / "c100.png"))))
    cols_few, cols_many = np.nonzero(few.any(0))[0], np.nonzero(many.any(0))[0]
    assert cols_many.max() - cols_few.max() > 40  # one stage more to the right
    assert cols_few.min() == cols_many.min()
    for blue, cols in ((few, cols_few), (many, cols_many)):
        line = blue[blue.sum(1).argmax()]  # the joining line: one row, end to end
        assert line[cols.min() : cols.max() - 10].mean() > 0.95
    spread_few = np.ptp(np.nonzero(few.any(1))[0])
    spread_many = np.ptp(np.nonzero(many.any(1))[0])
    assert spread_many < spread_few / 2  # 100x the games: intervals far narrower
