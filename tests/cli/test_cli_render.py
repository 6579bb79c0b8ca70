"""``ninepool render`` draws the path ``ninepool simulate`` computes, noise and seed included."""

import json

import cv2
import numpy as np
import pytest

from ninepool_ti import BALL_IDS, cli
from ninepool_ti.physics import paths

SHOTS = [
    {
        "id": "s1",
        "balls": {"cue": [0.81, 0.93], "1": [0.96, 1.47]},
        "action": {"V0": 1.5, "phi": 74.5},
    },
    {
        "id": "s2",
        "balls": {"cue": [0.6, 0.5], "3": [0.7, 1.6], "9": [0.3, 1.9]},
        "action": {"V0": 3.0, "phi": 80.0, "b": 0.3},
    },
]


def _file(tmp_path, name, **top):
    p = tmp_path / name
    p.write_text(json.dumps({"table": "9ft", "shots": SHOTS, **top}))
    return str(p)


def _render(monkeypatch, tmp_path, src, shot):
    """Run ``render`` and return the results it drew (and check it wrote a picture)."""
    drawn = []
    real = cli.shot_picture

    def spy(balls, on_table, results, *a, **kw):
        drawn.append(results)
        return real(balls, on_table, results, *a, **kw)

    monkeypatch.setattr(cli, "shot_picture", spy)
    png = tmp_path / f"{shot}.png"
    assert cli.main(["render", "--input", src, "--shot", shot, "--output", str(png)]) == 0
    img = cv2.imread(str(png))
    assert img is not None and img.std() > 10
    (res,) = drawn
    return res


def _endpoints(res):
    """Where each ball's drawn path ends, for the balls still on the table."""
    ps = paths(res.trace, 0, res.params)
    return {BALL_IDS[b]: ps[b][-1] for b in range(10) if res.on_table[0, b]}


def _simulated(tmp_path, src):
    out = tmp_path / "results.json"
    assert cli.main(["simulate", "--input", src, "--output", str(out)]) == 0
    return {r["id"]: r for r in json.loads(out.read_text())["results"]}


@pytest.mark.parametrize("shot", ["s1", "s2"])
def test_the_noisy_picture_ends_where_simulate_leaves_the_balls(monkeypatch, tmp_path, shot):
    noisy = _file(tmp_path, "noisy.json", noise="fastfiz", seed=3)
    exact = _file(tmp_path, "exact.json")
    want = _simulated(tmp_path, noisy)[shot]
    res = _render(monkeypatch, tmp_path, noisy, shot)
    ends = _endpoints(res)
    assert set(ends) == set(want["final"])
    for ball, xy in want["final"].items():
        np.testing.assert_allclose(ends[ball], xy, atol=2e-6)
    played = [want["action_played"][f] for f in ("V0", "phi", "theta", "a", "b")]
    np.testing.assert_allclose(res.actions[0], played, atol=1e-6)
    # And it is not the noiseless path.
    exact_ends = _endpoints(_render(monkeypatch, tmp_path, exact, shot))
    assert (
        exact_ends.keys() != ends.keys()
        or max(np.hypot(*(exact_ends[b] - ends[b])) for b in ends) > 1e-3
    )
