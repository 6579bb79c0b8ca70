"""The paired statistics of benchmarks/compare_agents.py (exact McNemar)."""

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from compare_agents import mcnemar  # noqa: E402


def test_mcnemar_counts_discordant_games_and_gives_the_exact_binomial_p():
    a = [1, 1, 1, 0, 1, 0]
    b = [0, 0, 0, 0, 1, 1]
    only_a, only_b, p = mcnemar(a, b)
    assert (only_a, only_b) == (3, 1)
    # Two-sided exact: 2 * P(X <= 1), X ~ Binomial(4, 1/2) = 2 * 5/16.
    assert p == pytest.approx(2 * (math.comb(4, 0) + math.comb(4, 1)) / 16)
    assert mcnemar([1, 0], [1, 0])[2] == 1.0  # no discordant game: no evidence
    # 20 games only the first ran out, none only the second: p = 2 / 2^20.
    assert mcnemar([1] * 20, [0] * 20)[2] == pytest.approx(2.0**-19)


def test_the_paired_ratio_interval_covers_the_ratio_and_narrows_with_games():
    from compare_agents import ratio_ci

    a = [1, 0, 0, 1] * 50  # 50%
    b = [1, 0, 0, 0] * 50  # 25%, always a subset of a's run-outs
    r, (lo, hi) = ratio_ci(a, b)
    assert r == pytest.approx(2.0) and lo < 2.0 < hi and lo > 1.3
    r4, (lo4, hi4) = ratio_ci(a * 4, b * 4)
    assert hi4 - lo4 < hi - lo
    assert ratio_ci([0, 1], [0, 0])[0] == float("inf")


def test_merged_runs_must_share_games_seed_and_noise(tmp_path):
    import json
    import types

    from compare_agents import merge

    def write(name, seed, agent):
        row = {"agent": agent, "run_out": [True, False], "pocketed": [9, 1]}
        doc = {"games": 2, "seed": seed, "noise": "fastfiz", "agents": [row]}
        (tmp_path / name).write_text(json.dumps(doc))
        return str(tmp_path / name)

    args = types.SimpleNamespace(merge=[write("a.json", 7, "rl"), write("b.json", 7, "mcts")])
    rows = merge(args)
    assert [r["agent"] for r in rows] == ["rl", "mcts"] and (args.games, args.seed) == (2, 7)
    # The same player with the same outcomes in two runs is kept once; other outcomes are not.
    args.merge.append(write("a.json", 7, "rl"))
    assert [r["agent"] for r in merge(args)] == ["rl", "mcts"]
    (tmp_path / "d.json").write_text(
        json.dumps(
            {
                "games": 2,
                "seed": 7,
                "noise": "fastfiz",
                "agents": [{"agent": "rl", "run_out": [False, False], "pocketed": [1, 1]}],
            }
        )
    )
    args.merge.append(str(tmp_path / "d.json"))
    assert [r["agent"] for r in merge(args)] == ["rl", "mcts", "rl"]
    # --labels renames the merged agents, one label each, in order.
    args.labels = ["a", "b", "c"]
    assert [r["agent"] for r in merge(args)] == ["a", "b", "c"]
    args.labels = ["a", "b"]
    with pytest.raises(SystemExit, match="one label per merged agent: 3"):
        merge(args)
    args.labels = None
    args.merge.append(write("c.json", 8, "greedy"))
    with pytest.raises(SystemExit, match="differ"):
        merge(args)
    assert math.isnan(__import__("compare_agents").ratio_ci([0, 0], [0, 0])[0])


def test_merge_reads_a_weights_json_and_refuses_what_it_cannot_pair(tmp_path):
    """--merge takes the provenance JSON of a weights file (its evaluation), and a JSON with
    no game-by-game outcomes, a foreign JSON or a missing file is one line, not a traceback."""
    import json
    import types

    from compare_agents import merge

    row = {"agent": "rl", "run_out": [True, False], "pocketed": [9, 1]}
    ev = {"games": 2, "seed": 7, "noise": "fastfiz", "agents": [row]}
    (tmp_path / "w.json").write_text(json.dumps({"commit": "x", "evaluation": ev}))
    mcts = dict(ev, agents=[dict(row, agent="mcts", run_out=[False, False])])
    (tmp_path / "m.json").write_text(json.dumps(mcts))
    args = types.SimpleNamespace(merge=[str(tmp_path / "w.json"), str(tmp_path / "m.json")])
    assert [r["agent"] for r in merge(args)] == ["rl", "mcts"]
    slim = dict(ev, agents=[{"agent": "rl", "pocketed": [9, 1]}])
    (tmp_path / "s.json").write_text(json.dumps({"evaluation": slim}))
    (tmp_path / "x.json").write_text("[1, 2]")
    for name, message in [
        ("s.json", "has no game-by-game outcomes"),
        ("x.json", "not a compare_agents.py JSON"),
        ("none.json", "cannot read it as JSON"),
    ]:
        with pytest.raises(SystemExit, match=message):
            merge(types.SimpleNamespace(merge=[str(tmp_path / "m.json"), str(tmp_path / name)]))


def test_figures_from_merged_runs_and_bad_outputs_refused_before_any_work(tmp_path):
    """--png and --continuation draw from merged runs (nothing played); a bad output path is
    one line before anything is read or played, and leaves no file behind."""
    import json
    import subprocess

    script = Path(__file__).resolve().parents[2] / "benchmarks" / "compare_agents.py"
    rng = __import__("numpy").random.default_rng(0)
    rows = [
        {
            "agent": name,
            "spec": name,
            "run_out": (rng.random(300) < p).tolist(),
            "pocketed": rng.integers(0, 9, 300).tolist(),
        }
        for name, p in (("a", 0.3), ("b", 0.2))
    ]
    (tmp_path / "r.json").write_text(
        json.dumps({"games": 300, "seed": 1, "noise": "fastfiz", "agents": rows})
    )

    def run(*extra):
        cmd = [sys.executable, str(script), "--merge", str(tmp_path / "r.json"), *extra]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=120)

    done = run("--png", str(tmp_path / "f6.png"), "--continuation", str(tmp_path / "c.png"))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "f6.png").stat().st_size > 10_000
    assert (tmp_path / "c.png").stat().st_size > 10_000
    (tmp_path / "d.png").mkdir()
    for extra, message in [
        (("--continuation", str(tmp_path / "c.jpg")), "'--continuation': must end in .png"),
        (("--png", str(tmp_path / "d.png")), "is a folder"),
        (("--json", str(tmp_path / "f6.png")), "'--json': must end in .json"),
    ]:
        bad = run(*extra, "--merge", str(tmp_path / "missing.json"))
        assert bad.returncode == 1 and message in bad.stderr, bad.stderr
        assert "Traceback" not in bad.stderr and "cannot read it" not in bad.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.png", "d.png", "f6.png", "r.json"]
