"""The replay page (ninepool_ti.io.html): one self-contained file, written by ``ninepool play``
and ``ninepool render``, and drawn by a real browser (headless Chromium) with every ball where
the simulator has it at the time the address asks for, and no console error."""

import json
import os
import re
import shutil
import subprocess

import cv2
import numpy as np
import pytest
from helpers import two_shot_game

from ninepool_ti.cli import main
from ninepool_ti.io import html as page
from ninepool_ti.io.animation import ball_positions
from ninepool_ti.io.render import BALL_COLOURS
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.table import make_table

TABLE = make_table("9ft")
R = DEFAULT.ball.R
WINDOW = (900, 760)
SHOT_FILE = {
    "table": "9ft",
    "shots": [
        {
            "id": "s1",
            "balls": {"cue": [0.8142, 0.9280], "1": [0.9583, 1.4662], "2": [0.3, 2.0]},
            "action": {"V0": 1.5, "phi": 75.009, "theta": 0.0, "a": 0.0, "b": 0.0},
        }
    ],
}


@pytest.fixture(scope="module")
def game():
    """The break and one shot at the ball on along its easiest macro (simulated, traced)."""
    brk, shot = recs = two_shot_game(TABLE)
    assert (brk.results.pocket[0, 1:] >= 0).any()  # the break pots a ball: one is hidden
    return recs


def page_data(text: str) -> dict:
    blob = re.search(r'<script id="replay-data" type="application/json">(.*?)</script>', text, re.S)
    return json.loads(blob.group(1))


def test_the_page_is_one_file_that_holds_the_exact_traces(game):
    text = page.replay_page(game, TABLE, names=("me",), title="two shots")
    # Nothing to fetch: no external script, style, image or link.
    assert not re.search(r"\b(src|href)\s*=", text) and "http" not in text
    assert "<canvas" in text and "requestAnimationFrame" in text
    data = page_data(text)
    assert [s["label"] for s in data["shots"]] == ["break", "shot 1"]
    for s, rec in zip(data["shots"], game):
        tr, k = rec.results.trace, int(rec.results.trace.length[0])
        np.testing.assert_allclose(s["times"], tr.times[0, :k], atol=1e-7)
        np.testing.assert_allclose(s["xy"], tr.states[0, :k, :, :2], atol=1e-7)
        assert s["state"] == np.round(tr.states[0, :k, :, 7]).astype(int).tolist()
    assert data["shots"][1]["call"].startswith(("legal", "no pot", "foul", "9"))
    assert data["shots"][1]["plan"].startswith("aims: ")


def test_play_and_render_write_one_html_page(tmp_path, capsys):
    out = tmp_path / "game.html"
    assert (
        main(["play", "--agent", "random", "--seed", "1", "--noise", "none", "--output", str(out)])
        == 0
    )
    assert os.listdir(tmp_path) == ["game.html"]  # no PNG beside it, no temporary file
    data = page_data(out.read_text())
    assert data["shots"][0]["label"] == "break" and "random, seed 1" in data["title"]
    shots = tmp_path / "shots.json"
    shots.write_text(json.dumps(SHOT_FILE))
    one = tmp_path / "shot.html"
    assert main(["render", "--input", str(shots), "--shot", "s1", "--output", str(one)]) == 0
    (shot,) = page_data(one.read_text())["shots"]
    assert shot["label"] == "s1" and shot["call"].startswith("legal: 1 in top-right pocket")
    capsys.readouterr()
    assert main(["play", "--agent", "random", "--output", str(tmp_path / "game.txt")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and ".html" in err and not (tmp_path / "game.txt").exists()


# ----- in a browser ------------------------------------------------------------------------------
def _find_chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.fixture(scope="module")
def chromium():
    """Headless Chromium: Debian's package, installed here if it is missing and we can."""
    path = _find_chromium()
    if path is None and shutil.which("apt-get") and os.geteuid() == 0:
        try:
            subprocess.run(
                ["apt-get", "install", "-y", "-q", "chromium"],
                capture_output=True,
                timeout=900,
                check=False,
            )
        except (OSError, subprocess.TimeoutExpired):
            pass
        path = _find_chromium()
    if path is None:
        pytest.skip(
            "headless Chromium is not installed and could not be installed here "
            "(apt-get install chromium)"
        )
    return path


def _run(chromium, url, *action):
    cmd = [
        chromium,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--hide-scrollbars",
        "--force-device-scale-factor=1",
        f"--window-size={WINDOW[0]},{WINDOW[1]}",
        "--virtual-time-budget=3000",
        "--enable-logging=stderr",
        "--v=0",
        *action,
        url,
    ]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    console = [line for line in p.stderr.splitlines() if ":CONSOLE" in line]
    assert console == [], console  # the page logs nothing, errors least of all
    return p.stdout


def _status(dom: str) -> dict:
    tag = re.search(r'<output id="status"([^>]*)>', dom).group(1)
    return dict(re.findall(r'data-([a-z0-9]+)="([^"]*)"', tag))


def _centroid(img, centre, r, colour, tol=8):
    """Centroid (col, row) and count of the pixels of ``colour`` (RGB) within r + 0.5 px of
    ``centre``."""
    c0, r0 = np.round(centre).astype(int)
    k = int(np.ceil(r)) + 1
    patch = img[r0 - k : r0 + k + 1, c0 - k : c0 + k + 1].astype(int)
    yy, xx = np.mgrid[-k : k + 1, -k : k + 1]
    inside = (xx + c0 - centre[0]) ** 2 + (yy + r0 - centre[1]) ** 2 <= (r + 0.5) ** 2
    hit = (np.abs(patch - np.array(colour)).max(-1) <= tol) & inside
    if not hit.any():
        return None, 0
    return np.array([xx[hit].mean() + c0, yy[hit].mean() + r0]), int(hit.sum())


def test_the_browser_draws_every_ball_where_the_simulator_has_it(game, chromium, tmp_path):
    path = page.write_replay(game, tmp_path / "game.html", TABLE, names=("me",))
    dur0 = float(game[0].results.trace.times[0, game[0].results.trace.length[0] - 1])
    res0 = game[0].results
    t0 = round(float(res0.pocket_time[0][res0.pocket[0] >= 0].min()) + 0.05, 3)
    # A moment of the break just after a ball dropped (shot and time), and one of the second
    # shot, given as a time on the whole replay's timeline.
    moments = [(f"#shot=0&t={t0}", 0, t0), (f"#t={dur0 + page.HOLD + 0.3:.6f}", 1, 0.3)]
    zoom = 270.0  # px per metre, the same in both runs (a headless window's viewport is not)
    for fragment, shot, t in moments:
        url = path.resolve().as_uri() + fragment + f"&scale={zoom}"
        st = _status(_run(chromium, url, "--dump-dom"))
        assert st["state"] == "ready" and int(st["shot"]) == shot
        assert float(st["t"]) == pytest.approx(t, abs=1e-6) and float(st["scale"]) == zoom
        scale, x0, y0 = float(st["scale"]), float(st["x0"]), float(st["y0"])
        png = tmp_path / f"shot{shot}.png"
        _run(chromium, url, f"--screenshot={png}")
        img = cv2.imread(str(png))[..., ::-1]  # RGB
        rec = game[shot]
        xy, vis = ball_positions(rec.results.trace, 0, [t])
        vis = vis[0] & np.asarray(rec.before.on_table, bool)
        start = np.asarray(rec.before.balls)
        moved = np.linalg.norm(xy[0] - start, axis=1)[vis].max()
        assert moved * scale > 6 * R * scale  # a ball has moved far: the time matters
        r_px = R * scale
        for b in range(10):
            want = np.array([x0 + xy[0, b, 0] * scale, y0 + (TABLE.l - xy[0, b, 1]) * scale])
            colour = BALL_COLOURS[b][::-1]
            got, n = _centroid(img, want, r_px, colour)
            if not vis[b]:  # (the 8 is as black as a pocket)
                assert n == 0 or b == 8, f"ball {b} was pocketed but is drawn"
                continue
            # The disc shows its colour round its number (the 9: a ring round a white band).
            assert n > 0.15 * np.pi * r_px**2, f"shot {shot}, ball {b}: {n} pixels"
            assert np.linalg.norm(got - want) < 1.5, f"shot {shot}, ball {b}: {got} vs {want}"
        assert (~vis).any()  # a ball has dropped (in the break) or was off the table
    # Without a moment in the address the page plays from the start (how far it got depends
    # on how many frames headless Chromium drew).
    dom = _run(chromium, path.resolve().as_uri(), "--dump-dom")
    st = _status(dom)
    assert st["state"] == "ready" and int(st["shot"]) == 0 and float(st["t"]) < 1.0
    assert re.search(r'<button id="play"[^>]*>pause</button>', dom)
