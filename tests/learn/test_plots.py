"""Pictures of a run (learn.plots): a loss trend that follows the losses without bias, and
losses.png / actions.png that are labelled and not blank."""

import json
from pathlib import Path

import cv2
import numpy as np

from learn.plots import changed, kalman_trend, plot_actions, plot_losses, trend_noise

DATA = Path(__file__).resolve().parents[1] / "data"
SIGMA = 0.01


def noisy_decay(seed: int, n: int = 40):
    """A loss-like series: a fast decay that levels off at 0.06, plus N(0, 0.01) noise."""
    t = np.arange(n)
    truth = 0.06 + 0.2 * np.exp(-t / 8)
    return truth, truth + np.random.default_rng(seed).normal(0, SIGMA, n)


def assert_picture(path, shape, coloured: float):
    """The PNG has the expected size and is not blank: more than a ``coloured`` share of its
    pixels are in colour (an empty figure, axes and words only, has none)."""
    img = cv2.imread(str(path))
    assert img is not None and img.shape == shape
    img = img.astype(int)
    assert ((img.max(-1) - img.min(-1)) > 60).mean() > coloured


def test_trend_follows_a_noisy_decay_without_bias():
    """Over 30 noisy copies of a curve that levels off, the trend is unbiased where the curve
    is flat (the old fixed-noise filter lay below every point there) and close to the truth."""
    late_resid, late_err, mae, end_err = [], [], [], []
    for seed in range(30):
        truth, y = noisy_decay(seed)
        level, _ = kalman_trend(y)
        late = slice(len(y) // 3, None)
        late_resid.append((y[late] - level[late]).mean())
        late_err.append((level[late] - truth[late]).mean())
        mae.append(np.abs(level - truth).mean())
        end_err.append(level[-1] - truth[-1])
    assert abs(np.mean(late_resid)) < 0.2 * SIGMA
    assert abs(np.mean(late_err)) < 0.2 * SIGMA
    assert np.mean(mae) < 0.5 * SIGMA and np.max(mae) < SIGMA
    assert abs(np.mean(end_err)) < 0.3 * SIGMA  # final_trend in summary.json
    assert np.sqrt(np.mean(np.square(end_err))) < SIGMA


def test_fitted_noise_recovers_the_noise_of_a_random_walk_plus_noise():
    rng = np.random.default_rng(1)
    level = np.cumsum(rng.normal(0, 0.02, 2000))
    y = level + rng.normal(0, 0.05, 2000)
    s2, v_level, v_slope = trend_noise(y)
    assert 0.8 < np.sqrt(s2) / 0.05 < 1.2
    assert 0.5 < np.sqrt(v_level) / 0.02 < 2.0
    assert v_slope < 0.1 * v_level


def test_trend_handles_missing_and_degenerate_series():
    truth, y = noisy_decay(0)
    y[5] = np.nan
    level, slope = kalman_trend(y)
    assert np.isfinite(level).all() and np.isfinite(slope).all()
    assert abs(level[5] - truth[5]) < 3 * SIGMA
    flat, flat_slope = kalman_trend(np.full(10, 0.3))
    assert np.all(flat == 0.3) and np.all(flat_slope == 0)
    assert len(kalman_trend(np.array([]))[0]) == 0


def test_losses_of_a_real_run_are_not_undercut_by_their_trend(tmp_path):
    """Regression: the losses of a cpu.yaml run, whose old trend sat below every loss from
    step 300 on. Now about half of the losses there lie above the trend and the final trend
    is where the losses levelled off."""
    doc = json.loads((DATA / "regression_kalman_trend_below_losses.json").read_text())
    x = np.array(doc["updates"])
    keys = ("loss_total", "loss_q", "loss_pi")
    rows = [
        {"updates": int(u), **{f"losses/{k}": doc[k][i] for k in keys}} for i, u in enumerate(x)
    ]
    info = plot_losses(rows, tmp_path / "losses.png")
    assert_picture(tmp_path / "losses.png", (440, 1210, 3), 0.005)
    late = x >= 300
    for k in keys:
        y = np.array(doc[k])
        level, _ = kalman_trend(y)
        above = (y[late] > level[late]).mean()
        assert 0.3 < above < 0.7, k
        assert abs((y[late] - level[late]).mean()) < 0.25 * np.std(np.diff(y[late])), k
        tail = np.median(y[-8:])
        assert abs(info[k]["final_trend"] - tail) < 0.01, k  # was 0.038 for l at 0.065
        assert info[k]["final_trend"] > 0  # a squared error's trend (l_A ended at -0.023)
    conv = info["loss_q"]["converged_at_update"]
    assert conv is not None and 500 < conv < 900


def test_a_loss_that_only_scatters_gets_no_convergence_line(tmp_path):
    """Regression: make demo's 3-minute run, whose losses scatter about one level, was drawn
    with "90% of its change done at step 533", a mark of a change that is noise. Now a
    series that only scatters is flagged unchanged and gets no line; one that falls gets it."""
    rng = np.random.default_rng(1)
    flat = 0.2 + rng.normal(0, 0.03, 200)
    _, decay = noisy_decay(2, n=200)
    assert not changed(flat) and changed(decay)
    assert not changed(np.full(50, 0.1)) and not changed(flat[:5])  # constant; too short
    rows = [
        {
            "updates": 4 * i,
            "losses/loss_total": (f + d) / 2,
            "losses/loss_q": f,
            "losses/loss_pi": d,
        }
        for i, (f, d) in enumerate(zip(flat, decay))
    ]
    info = plot_losses(rows, tmp_path / "losses.png")
    assert info["loss_q"]["changed"] is False and info["loss_q"]["converged_at_update"] is None
    assert info["loss_pi"]["changed"] is True
    conv = info["loss_pi"]["converged_at_update"]  # 90% of the fall is done at t = 8 ln 10
    assert conv is not None and 4 * 10 < conv < 4 * 40


def test_a_loss_still_drifting_at_the_end_gets_no_convergence_line(tmp_path):
    """Regression: make demo's l_A rose steadily over its whole run and was drawn with "90% of
    its change done at step 1081" (of 1,270), which reads as settled. A steady drift now gets
    no line and is called still rising (or falling); a decay that levels off keeps its line."""
    rng = np.random.default_rng(3)
    n = 300
    rising = np.linspace(0.19, 0.22, n) + rng.normal(0, 0.02, n)
    falling = rising[::-1].copy()
    _, decay = noisy_decay(4, n=n)
    rows = [
        {"updates": 4 * i, "losses/loss_total": r, "losses/loss_q": f, "losses/loss_pi": d}
        for i, (r, f, d) in enumerate(zip(rising, falling, decay))
    ]
    info = plot_losses(rows, tmp_path / "losses.png")
    for k in ("loss_total", "loss_q"):
        assert info[k]["changed"] is True and info[k]["settled"] is False, k
        assert info[k]["converged_at_update"] is None, k
    assert info["loss_pi"]["settled"] is True
    assert 4 * 10 < info["loss_pi"]["converged_at_update"] < 4 * 40
    assert_picture(tmp_path / "losses.png", (440, 1210, 3), 0.005)


def test_the_legend_names_the_drift(tmp_path, monkeypatch):
    """The legend says which way an unsettled loss drifts."""
    import matplotlib.axes

    labels = []
    real_legend = matplotlib.axes.Axes.legend

    def spy(ax, *a, **kw):
        labels.extend(t for t in ax.get_legend_handles_labels()[1])
        return real_legend(ax, *a, **kw)

    monkeypatch.setattr(matplotlib.axes.Axes, "legend", spy)
    rng = np.random.default_rng(5)
    up = np.linspace(0.1, 0.2, 200) + rng.normal(0, 0.01, 200)
    rows = [
        {"updates": i, "losses/loss_total": u, "losses/loss_q": u, "losses/loss_pi": d}
        for i, (u, d) in enumerate(zip(up, up[::-1]))
    ]
    plot_losses(rows, tmp_path / "losses.png")
    assert "l: still rising at the end" in labels and "l_a: still falling at the end" in labels
    assert not any("90%" in t for t in labels)


def test_a_trend_that_turned_is_not_called_still_falling():
    """A loss that fell and then rose over its last quarter: its legend says so, where the
    overall direction alone said "still falling at the end" (a demo's losses.png)."""
    from learn.plots import drift

    x = np.linspace(0, 1, 400)
    turned = 0.14 - 0.06 * x + 0.12 * np.clip(x - 0.6, 0, None)  # down, then up after 60%
    assert turned[-1] < turned[0] and turned[-1] > turned[300]
    assert drift(turned) == "fell, then rising at the end"
    assert drift(-turned) == "rose, then falling at the end"
    assert drift(np.linspace(1, 0, 50)) == "still falling at the end"
    assert drift(np.linspace(0, 1, 50)) == "still rising at the end"


def test_actions_png_is_drawn(tmp_path):
    rng = np.random.default_rng(0)
    shots = [
        {
            "pocket": int(rng.integers(-1, 6)),
            "dpsi": float(rng.normal(0, 0.5)),
            "V0": float(rng.uniform(1, 6)),
            "a": float(rng.uniform(-0.5, 0.5)),
            "b": float(rng.uniform(-0.5, 0.5)),
            "dist": float(rng.uniform(0.1, 2.5)),
            "cue": [float(rng.uniform(0, 1.27)), float(rng.uniform(0, 2.54))],
            "reward": float(rng.choice([-1.0, 0.0, 1.0])),
        }
        for _ in range(25)
    ]
    plot_actions(shots, tmp_path / "actions.png")
    assert_picture(tmp_path / "actions.png", (620, 1300, 3), 0.05)
