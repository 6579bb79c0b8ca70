"""What a newcomer's review of the commands found (session 19): each was a traceback, an
option dropped without a word, or an output that did not say what it measured."""

import json
import os

import pytest

from ninepool_ti.cli import main
from ninepool_ti.game import runout
from ninepool_ti.physics import runtime

from .test_cli_errors import GOOD, one_line


@pytest.mark.parametrize(
    "value, says",
    [("-1", "must be a whole number >= 1"), ("0", "must be a whole number >= 1"), ("2.5", "")],
)
def test_a_bad_mcts_max_macros_is_one_line_before_any_game(monkeypatch, capsys, value, says):
    # -1 was a traceback from inside Omega(s) after the break; 0 quietly meant "no cap".
    monkeypatch.setattr(runout, "play_run", lambda *a, **kw: pytest.fail("played"))
    assert main(["eval", "--agent", f"mcts:max_macros={value}", "--games", "1", "--quiet"]) == 2
    line = one_line(capsys)
    assert f"'max_macros' {says}" in line


def test_a_checkpoint_in_the_spec_and_in_the_flag_is_refused(tmp_path, capsys):
    # The flag was ignored: a damaged file there went unread and the run exited 0.
    args = ["eval", "--agent", f"rl:checkpoint={tmp_path / 'a.pt'}", "--games", "1"]
    assert main([*args, "--checkpoint", str(tmp_path / "b.pt"), "--quiet"]) == 2
    line = one_line(capsys)
    assert "--checkpoint" in line and "given twice" in line


def test_eval_records_the_table_the_checkpoint_and_the_command(tmp_path, capsys):
    js = tmp_path / "e.json"
    args = ["eval", "--agent", "rl:max_steps=8", "--noise", "none", "--games", "1", "--quiet"]
    weights = os.path.join("learn", "weights", "cpu_fastfiz.pt")
    full = [*args, "--table", "7ft", "--checkpoint", weights, "--json", str(js)]
    assert main(full) == 0
    out = json.loads(js.read_text())
    assert out["table"] == "7ft" and out["checkpoint"] == weights
    assert out["command"] == "ninepool " + " ".join(full)
    said = capsys.readouterr().out
    assert said.startswith(f"rl:max_steps=8 --checkpoint {weights} (none): run-out ")
    assert " over 1 game; " in said  # not "1 games"


def test_eval_says_it_wrote_a_picture_given_alone(tmp_path, capsys):
    png = tmp_path / "h.png"
    assert main(["eval", "--agent", "random", "--games", "1", "--quiet", "--png", str(png)]) == 0
    assert capsys.readouterr().out.rstrip().endswith(f"ms/decision; wrote {png}")
    assert png.exists()


def test_a_noise_scale_of_zero_is_refused_at_the_command_line(monkeypatch, capsys):
    # It counted as noise: the planners searched exact shots with their noisy defaults.
    monkeypatch.setattr(runout, "play_run", lambda *a, **kw: pytest.fail("played"))
    assert main(["eval", "--noise", "fastfiz*0", "--games", "1", "--quiet"]) == 2
    assert "is no noise: give none" in one_line(capsys)


def test_render_refuses_a_scale_for_a_replay_page(tmp_path, capsys):
    (tmp_path / "in.json").write_text(json.dumps(GOOD))
    out = tmp_path / "out" / "s.html"
    args = ["render", "--input", str(tmp_path / "in.json"), "--shot", "s1", "--output", str(out)]
    assert main([*args, "--scale", "100"]) == 2
    line = one_line(capsys)
    assert "--scale" in line and "replay page" in line
    assert not (tmp_path / "out").exists()
    assert main(args) == 0 and out.exists()  # without it, the page is written


def test_side_by_side_time_leaves_the_compilation_out(monkeypatch):
    # The merged games' time was the whole wall time, the kernels' first compile included:
    # 2 games side by side read 420 ms a decision against 9 ms one by one.
    from ninepool_ti.agents import make_agent

    agent = make_agent("random")
    real = runout.play_runs(agent, [0, 1], 3, side_by_side=2)
    assert all(t > 0 for r in real for t in r.decision_s)
    calls = []

    def compiling():  # every second after the first call counted as compiling
        calls.append(1)
        return 0.0 if len(calls) == 1 else 1e9

    monkeypatch.setattr(runtime, "compile_seconds", compiling)
    res = runout.play_runs(agent, [0, 1], 3, side_by_side=2)
    assert [r.run_out for r in res] == [r.run_out for r in real]
    assert all(t == 0.0 for r in res for t in r.decision_s)


@pytest.mark.parametrize("flag", ["--json", "--png"])
def test_an_empty_output_name_is_refused_not_taken_for_none(monkeypatch, capsys, flag):
    # --json "" ran the games and wrote nothing, without a word.
    monkeypatch.setattr(runout, "play_run", lambda *a, **kw: pytest.fail("played"))
    assert main(["eval", "--games", "1", "--quiet", flag, ""]) == 2
    line = one_line(capsys)
    assert flag in line and "needs a file name" in line
