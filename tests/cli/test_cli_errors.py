"""Each input of issue 14's list: one line on stderr naming the file, shot or option, exit
status 2, nothing left behind; outputs written whole (both or neither), folders made, files
readable by others."""

import json
import math
import os
import signal

import numpy as np
import pytest

from ninepool_ti import cli
from ninepool_ti.cli import main
from ninepool_ti.errors import InputError
from ninepool_ti.io import outputs, parse_shots

SHOT = {
    "id": "s1",
    "balls": {"cue": [0.8142, 0.928], "1": [0.9583, 1.4662]},
    "action": {"V0": 1.5, "phi": 75.0},
}
GOOD = {"table": "9ft", "shots": [SHOT]}


def _doc(**top):
    d = json.loads(json.dumps(GOOD))
    d.update(top)
    return d


def _with(path, value):
    """GOOD with the value at dotted ``path`` inside the shot (e.g. "context.break")."""
    d = json.loads(json.dumps(GOOD))
    node = d["shots"][0]
    *head, last = path.split(".")
    for k in head:
        node = node.setdefault(k, {})
    node[last] = value
    return d


def _text(doc, **raw):
    """JSON text of doc, with "@NAME@" strings replaced by raw[NAME] (numbers json cannot
    write)."""
    t = json.dumps(doc)
    for k, v in raw.items():
        t = t.replace(f'"@{k}@"', v)
    return t


def one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err and "Warning" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def simulate(tmp_path, data: bytes, *extra):
    src = tmp_path / "in.json"
    src.write_bytes(data)
    out_dir = tmp_path / "out"
    out_dir.mkdir(exist_ok=True)
    code = main(["simulate", "--input", str(src), "--output", str(out_dir / "r.json"), *extra])
    return code, out_dir


FILE_FAULTS = [
    ("utf-16", json.dumps(GOOD).encode("utf-16"), "UTF-16"),
    ("utf-16 without a mark", json.dumps(GOOD).encode("utf-16-le"), "UTF-16"),
    ("utf-32", json.dumps(GOOD).encode("utf-32"), "UTF-32"),
    ("latin-1", json.dumps(GOOD).replace("s1", "s\u00e9").encode("latin-1"), "not UTF-8"),
    ("nested 100,000 deep", b"[" * 100_000 + b"]" * 100_000, "nested too deeply"),
    ("objects nested 100,000 deep", b'{"a":' * 100_000 + b"1" + b"}" * 100_000, "nested"),
    ("10^400", _text(_with("action.V0", "@N@"), N="1" + "0" * 400).encode(), "401 digits"),
    ("5,000 digits", _text(_with("action.V0", "@N@"), N="9" * 5000).encode(), "5000 digits"),
    ("1e400", _text(_with("action.V0", "@N@"), N="1e400").encode(), "'action.V0'"),
    ("NaN", _text(_with("balls.cue", ["@N@", 0.5]), N="NaN").encode(), "'balls.cue'"),
    ("+1e308", json.dumps(_with("balls.cue", [1e308, 0.5])).encode(), "'balls.cue'"),
    ("-1e308", json.dumps(_with("action.phi", -1e308)).encode(), "'action.phi'"),
    ("a = 1e308", json.dumps(_with("action.a", 1e308)).encode(), "'action.a'"),
    ("table [1]", json.dumps(_doc(table=[1])).encode(), "'table'"),
    ("table {}", json.dumps(_doc(table={"w": 1})).encode(), "'table'"),
    ("table 10ft", json.dumps(_doc(table="10ft")).encode(), "'table'"),
    ("seed 2^64", json.dumps(_doc(seed=2**64)).encode(), "'seed'"),
    ("seed -1", json.dumps(_doc(seed=-1)).encode(), "'seed'"),
    ("seed 1.5", json.dumps(_doc(seed=1.5)).encode(), "'seed'"),
    ("fouls 'abc'", json.dumps(_with("context.fouls_in_a_row", "abc")).encode(), "fouls_in"),
    (
        "fouls 1e400",
        _text(_with("context.fouls_in_a_row", "@N@"), N="1e400").encode(),
        "fouls_in_a_row",
    ),
    ("fouls [1]", json.dumps(_with("context.fouls_in_a_row", [1])).encode(), "fouls_in_a_row"),
    ("fouls 3", json.dumps(_with("context.fouls_in_a_row", 3)).encode(), "fouls_in_a_row"),
    ("fouls true", json.dumps(_with("context.fouls_in_a_row", True)).encode(), "fouls_in"),
    ("break 'no'", json.dumps(_with("context.break", "no")).encode(), "'context.break'"),
    ("break 1", json.dumps(_with("context.break", 1)).encode(), "'context.break'"),
    ("push_out 'yes'", json.dumps(_with("context.push_out", "yes")).encode(), "push_out"),
    ("noise fastfiz*nan", json.dumps(_doc(noise="fastfiz*nan")).encode(), "'noise'"),
    ("noise fastfiz*inf", json.dumps(_doc(noise="fastfiz*inf")).encode(), "'noise'"),
    ("noise fastfiz*-1", json.dumps(_doc(noise="fastfiz*-1")).encode(), "'noise'"),
    ("noise fastfiz*", json.dumps(_doc(noise="fastfiz*")).encode(), "'noise'"),
    ("noise fastfiz*1e9", json.dumps(_doc(noise="fastfiz*1e9")).encode(), "'noise'"),
    ("id a list", json.dumps(_with("id", ["s"])).encode(), "'id'"),
    ("a repeated key", json.dumps(GOOD).replace('"V0": 1.5', '"V0": 1.5, "V0": 9').encode(), "V0"),
    ("truncated", json.dumps(GOOD)[:40].encode(), "not valid JSON"),
    ("a folder", None, "is a folder"),
]


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("name,data,says", FILE_FAULTS, ids=[f[0] for f in FILE_FAULTS])
def test_a_bad_shot_file_is_one_line_naming_it(tmp_path, capsys, name, data, says):
    if data is None:
        (tmp_path / "in.json").mkdir()
        out_dir = tmp_path / "out"
        out_dir.mkdir()
        code = main(
            ["simulate", "--input", str(tmp_path / "in.json"), "--output", str(out_dir / "r.json")]
        )
    else:
        code, out_dir = simulate(tmp_path, data, "--rules", "nine-ball")
    line = one_line(capsys)
    assert code == 2 and "in.json" in line and says in line, line
    assert os.listdir(out_dir) == []


def test_break_is_read_as_json_booleans_only(tmp_path, capsys):
    """ "no" was read as true; true and false still work, and change the verdict's basis."""
    for flag in (True, False):
        code, out_dir = simulate(
            tmp_path, json.dumps(_with("context.break", flag)).encode(), "--rules", "nine-ball"
        )
        assert code == 0
        assert json.loads((out_dir / "r.json").read_text())["results"][0]["verdict"]


OPTION_FAULTS = [
    *[(["--trace", "--trace-step", v], "--trace-step") for v in ("0", "nan", "-1", "1e-9", "inf")],
    (["--table", "10ft"], "--table"),
]


@pytest.mark.parametrize("extra,option", OPTION_FAULTS, ids=[" ".join(f[0]) for f in OPTION_FAULTS])
def test_a_bad_simulate_option_is_one_line_not_the_usage(tmp_path, capsys, extra, option):
    with pytest.raises(SystemExit) as e:
        simulate(tmp_path, json.dumps(GOOD).encode(), *extra)
    line = one_line(capsys)
    assert e.value.code == 2 and option in line and line.startswith("ninepool simulate: error:")
    assert os.listdir(tmp_path / "out") == []


def test_the_shortest_trace_step_is_accepted(tmp_path):
    code, out_dir = simulate(tmp_path, json.dumps(GOOD).encode(), "--trace", "--trace-step", "1e-3")
    assert code == 0
    res = json.loads((out_dir / "r.json").read_text())["results"][0]
    assert len(res["trace"]["cue"]) > res["t_total"] / 1e-3  # sampled at least every ms


def test_the_results_may_not_overwrite_the_shots(tmp_path, capsys):
    src = tmp_path / "in.json"
    src.write_text(json.dumps(GOOD))
    for out in (src, tmp_path / "." / "in.json"):
        assert main(["simulate", "--input", str(src), "--output", str(out)]) == 2
        line = one_line(capsys)
        assert "--output" in line and "is the --input file" in line
        assert json.loads(src.read_text()) == GOOD


def test_a_trace_step_without_trace_is_refused_not_ignored(tmp_path, capsys):
    code, out_dir = simulate(tmp_path, json.dumps(GOOD).encode(), "--trace-step", "0.05")
    line = one_line(capsys)
    assert code == 2 and "--trace-step" in line and "--trace" in line.split("--trace-step")[1]
    assert os.listdir(out_dir) == []


def test_trace_alone_samples_at_the_default_step(tmp_path):
    code, out_dir = simulate(tmp_path, json.dumps(GOOD).encode(), "--trace")
    assert code == 0
    res = json.loads((out_dir / "r.json").read_text())["results"][0]
    steps = res["t_total"] / cli.TRACE_STEP
    assert steps - 1 <= len(res["trace"]["cue"]) <= steps + 12  # samples, plus the events


@pytest.mark.parametrize("flag,value", [("--fps", "10"), ("--mode", "event"), ("--mode", "fps")])
def test_frame_options_with_a_replay_page_are_refused(tmp_path, monkeypatch, capsys, flag, value):
    monkeypatch.setattr(cli, "play_run", lambda *a, **kw: pytest.fail("played"))
    out = tmp_path / "g.html"
    assert main(["play", "--output", str(out), flag, value]) == 2
    line = one_line(capsys)
    assert flag in line and "replay page" in line
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize(
    "args,option",
    [
        (["render", "--shot", "s1", "--output", "OUT/r.png", "--scale", v], "--scale")
        for v in ("0", "-300", "100000", "nan")
    ]
    + [
        (["eval", "--seed", "-1"], "--seed"),
        (["eval", "--seed", str(2**64)], "--seed"),
        (["eval", "--games", "0"], "--games"),
        (["eval", "--side-by-side", "0"], "--side-by-side"),
        (["play", "--seed", "-1", "--output", "OUT/g.gif"], "--seed"),
    ],
)
def test_bad_options_of_other_commands(tmp_path, capsys, args, option):
    (tmp_path / "in.json").write_text(json.dumps(GOOD))
    args = [a.replace("OUT", str(tmp_path / "out")) for a in args]
    if args[0] == "render":
        args += ["--input", str(tmp_path / "in.json")]
    with pytest.raises(SystemExit) as e:
        main(args)
    line = one_line(capsys)
    assert e.value.code == 2 and option in line
    assert not (tmp_path / "out").exists()


# ----- outputs ---------------------------------------------------------------------------------
def test_simulate_refuses_a_folder_or_a_name_without_json(tmp_path, capsys):
    data = json.dumps(GOOD).encode()
    (tmp_path / "out" / "d.json").mkdir(parents=True)
    for target in ("d.json", "d", "r.txt"):
        src = tmp_path / "in.json"
        src.write_bytes(data)
        code = main(["simulate", "--input", str(src), "--output", str(tmp_path / "out" / target)])
        line = one_line(capsys)
        assert code == 2 and "--output" in line
    assert os.listdir(tmp_path / "out") == ["d.json"]
    assert os.listdir(tmp_path / "out" / "d.json") == []


def test_missing_folders_are_made_and_files_follow_the_umask(tmp_path):
    src = tmp_path / "in.json"
    src.write_text(json.dumps(GOOD))
    old = os.umask(0o027)
    try:
        target = tmp_path / "a" / "b" / "r.json"
        assert main(["simulate", "--input", str(src), "--output", str(target)]) == 0
        assert oct(target.stat().st_mode & 0o777) == oct(0o640)
        os.umask(0o022)
        assert main(["simulate", "--input", str(src), "--output", str(target)]) == 0
        assert oct(target.stat().st_mode & 0o777) == oct(0o644)
    finally:
        os.umask(old)
    assert os.listdir(target.parent) == ["r.json"]  # no temporary file left


def test_an_output_under_a_file_is_refused_before_work(tmp_path, capsys):
    (tmp_path / "afile").write_text("")
    src = tmp_path / "in.json"
    src.write_text(json.dumps(GOOD))
    code = main(["simulate", "--input", str(src), "--output", str(tmp_path / "afile/x/r.json")])
    assert code == 2 and "afile" in one_line(capsys)


def test_an_interrupted_simulate_leaves_nothing(tmp_path, monkeypatch, capsys):
    """Ctrl-C in the second launch of a chunked --trace run: exit 130, no file, no .tmp, and
    no folder made."""
    from ninepool_ti.io import shotfile

    calls = []
    real = shotfile.simulate_shots

    def interrupted(*a, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*a, **kw)

    monkeypatch.setattr(shotfile, "TRACE_CHUNK", 1)
    monkeypatch.setattr(shotfile, "simulate_shots", interrupted)
    doc = _doc()
    doc["shots"].append({**SHOT, "id": "s2"})
    src = tmp_path / "in.json"
    src.write_text(json.dumps(doc))
    out = tmp_path / "out" / "new" / "r.json"
    (tmp_path / "out").mkdir()
    assert main(["simulate", "--input", str(src), "--output", str(out), "--trace"]) == 130
    assert os.listdir(tmp_path / "out") == []


def test_streamed_trace_chunks_give_the_same_file(tmp_path, monkeypatch):
    """--trace streams TRACE_CHUNK shots at a time; the noise of shot k still draws from
    (seed, k), so one shot per chunk writes the same bytes as one chunk for all."""
    doc = _doc(noise="fastfiz", seed=7)
    doc["shots"] += [
        {**SHOT, "id": f"s{k}", "action": {"V0": 1 + k / 2, "phi": 70.0 + k}} for k in (2, 3)
    ]
    src = tmp_path / "in.json"
    src.write_text(json.dumps(doc))
    files = []
    for chunk in (1, 64):
        monkeypatch.setattr(cli, "TRACE_CHUNK", chunk)
        out = tmp_path / f"r{chunk}.json"
        assert (
            main(
                [
                    "simulate",
                    "--input",
                    str(src),
                    "--output",
                    str(out),
                    "--trace",
                    "--rules",
                    "nine-ball",
                ]
            )
            == 0
        )
        files.append(out.read_bytes())
    assert files[0] == files[1]
    played = [r["action_played"]["V0"] for r in json.loads(files[0])["results"]]
    assert len(set(played)) == 3 and played[0] != 1.5  # perturbed, each its own draw


def test_the_streamed_json_is_laid_out_as_json_dump_would():
    import io

    items = [{"id": "a", "x": [1.5, [2, 3]], "d": {}}, {"id": "b", "e": []}]
    f = io.StringIO()
    assert outputs.write_json_stream(f, {"table": "9ft"}, "results", iter(items)) == 2
    assert f.getvalue() == json.dumps({"table": "9ft", "results": items}, indent=1)
    f = io.StringIO()
    outputs.write_json_stream(f, {}, "results", iter([]))
    assert json.loads(f.getvalue()) == {"results": []}


@pytest.mark.parametrize(
    "flags,option",
    [
        (["--json", "DIR"], "--json"),
        (["--json", "e.txt"], "--json"),
        (["--json", "AFILE/x/e.json"], "--json"),
        (["--png", "AFILE/x/h.png"], "--png"),
        (["--png", "h.jpg"], "--png"),
        (["--json", "DIR.json"], "--json"),
        (["--noise", "fastfiz*nan"], "--noise"),
    ],
)
def test_eval_checks_its_outputs_before_the_first_game(
    tmp_path, monkeypatch, capsys, flags, option
):
    played = []
    monkeypatch.setattr(cli, "evaluate", lambda *a, **kw: played.append(1))
    (tmp_path / "DIR").mkdir()
    (tmp_path / "DIR.json").mkdir()
    (tmp_path / "AFILE").write_text("")
    flags = [
        str(tmp_path / f) if f[0].isupper() or f.endswith(("txt", "jpg")) else f for f in flags
    ]
    assert main(["eval", "--games", "1", "--quiet", *flags]) == 2
    assert option in one_line(capsys) and played == []
    assert sorted(os.listdir(tmp_path)) == ["AFILE", "DIR", "DIR.json"]


def test_a_folder_that_takes_no_files_is_found_before_the_first_game(tmp_path, monkeypatch, capsys):
    """Regression: os.access says yes to root for a folder no file can be made in (here one
    where making a file fails, as /proc or a read-only mount does), so eval played every game
    and then failed, naming its temporary file. The check now makes and removes a file there
    first; the probe leaves nothing, and a writer's failure names the user's file."""
    played = []
    monkeypatch.setattr(cli, "evaluate", lambda *a, **kw: played.append(1))
    target = tmp_path / "ro" / "e.json"
    (tmp_path / "ro").mkdir()
    real = outputs.tempfile.mkstemp

    def refuse(*a, dir=None, **kw):
        if os.path.abspath(dir) == str(tmp_path / "ro"):
            raise PermissionError(13, "Read-only file system")
        return real(*a, dir=dir, **kw)

    monkeypatch.setattr(outputs.tempfile, "mkstemp", refuse)
    assert main(["eval", "--games", "1", "--quiet", "--json", str(target)]) == 2
    err = one_line(capsys)
    assert "--json" in err and "takes no files (Read-only file system)" in err
    assert played == [] and os.listdir(tmp_path / "ro") == []
    outputs.check_output(str(tmp_path / "ok.json"), "--json")
    assert os.listdir(tmp_path) == ["ro"]
    with pytest.raises(Exception, match=r"could not write '.*e\.json': Read-only file system"):
        with outputs.Outputs() as out:
            out.path(str(target))


def test_eval_makes_folders_and_writes_the_json_and_png(tmp_path):
    js, png = tmp_path / "runs" / "e.json", tmp_path / "missing" / "dir" / "h.png"
    args = [
        "eval",
        "--agent",
        "random",
        "--games",
        "1",
        "--quiet",
        "--json",
        str(js),
        "--png",
        str(png),
    ]
    assert main(args) == 0
    assert json.loads(js.read_text())["games"] == 1
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert os.listdir(png.parent) == ["h.png"]


def test_eval_side_by_side_plays_the_same_games(tmp_path, capsys):
    out, said = {}, {}
    for side in ("1", "3", "6"):
        js = tmp_path / f"e{side}.json"
        args = ["eval", "--agent", "mcts:max_steps=20", "--games", "4", "--seed", "2"]
        assert main([*args, "--side-by-side", side, "--quiet", "--json", str(js)]) == 0
        out[side] = json.loads(js.read_text())
        said[side] = capsys.readouterr().err
    for key in ("run_out_rate", "consecutive_hist", "shots"):
        assert out["1"][key] == out["3"][key] == out["6"][key], key
    # More side by side than games: said, in one line, and the games are the same.
    assert "warning" not in said["1"] + said["3"]
    warned = [line for line in said["6"].splitlines() if "warning" in line]
    assert warned == [
        "ninepool: warning: --side-by-side 6 is more than --games 4: the 4 game(s) run at once"
    ]
    assert out["1"]["shots"] > 4  # some runs went on: the searches did more than one shot


def test_a_default_side_by_side_above_the_games_is_not_said(tmp_path, capsys):
    out = tmp_path / "v.json"
    # fit-value plays 16 side by side by default: 2 games are no mistake of the user's.
    main(["fit-value", "--agent", "random", "--games", "2", "--quiet", "--out", str(out)])
    assert "side-by-side" not in capsys.readouterr().err
    main(
        [
            "fit-value",
            "--agent",
            "random",
            "--games",
            "2",
            "--side-by-side=3",
            "--quiet",
            "--out",
            str(out),
        ]
    )
    assert "--side-by-side 3 is more than --games 2" in capsys.readouterr().err


def test_ctrl_c_while_eval_plots_leaves_neither_file(tmp_path, monkeypatch, capsys):
    real = cli.plot_hist

    def plot_then_interrupt(summaries, path, **kw):
        real(summaries, path, **kw)  # a PNG half made is a PNG made, then Ctrl-C
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "plot_hist", plot_then_interrupt)
    js = tmp_path / "out" / "e.json"
    args = ["eval", "--agent", "random", "--games", "1", "--quiet", "--json", str(js)]
    assert main(args) == 130
    assert not (tmp_path / "out").exists()  # no JSON, no PNG, no .tmp, no folder


def test_ctrl_c_between_the_renames_is_held_until_both_are_in_place(tmp_path, monkeypatch):
    real = os.replace
    moved = []

    def replace_with_a_signal(a, b):
        if not moved:
            os.kill(os.getpid(), signal.SIGINT)
        real(a, b)
        moved.append(b)

    monkeypatch.setattr(outputs.os, "replace", replace_with_a_signal)
    with pytest.raises(KeyboardInterrupt):
        with outputs.Outputs() as out:
            outputs.write_json(out.path(tmp_path / "a.json"), [1])
            outputs.write_json(out.path(tmp_path / "b.json"), [2])
    assert sorted(os.listdir(tmp_path)) == ["a.json", "b.json"] and len(moved) == 2


@pytest.mark.parametrize("target", ["x", "DIR", "DIR.png", "x.jpg"])
@pytest.mark.parametrize("command", ["render", "features"])
def test_picture_outputs_need_a_png_name(tmp_path, capsys, command, target):
    (tmp_path / "DIR").mkdir()
    (tmp_path / "DIR.png").mkdir()
    (tmp_path / "in.json").write_text(json.dumps(GOOD))
    (tmp_path / "state.json").write_text(json.dumps({"balls": SHOT["balls"]}))
    out = str(tmp_path / target)
    if command == "render":
        args = ["render", "--input", str(tmp_path / "in.json"), "--shot", "s1", "--output", out]
    else:
        args = ["features", "--state", str(tmp_path / "state.json"), "--output", out]
    assert main(args) == 2
    assert "--output" in one_line(capsys)
    assert sorted(os.listdir(tmp_path)) == ["DIR", "DIR.png", "in.json", "state.json"]


@pytest.mark.parametrize("command", ["render", "features"])
def test_a_full_disk_names_the_users_picture_and_the_cause(tmp_path, capsys, monkeypatch, command):
    """cv2.imwrite only returned False (after libpng printed to stderr), so a full disk was
    "could not write image '.r.png.x1y2.tmp.png'": two lines, the temporary file, no cause."""
    import builtins
    import errno

    real_open = builtins.open

    def full(path, mode="r", *a, **kw):
        if "w" in mode and str(path).endswith(".tmp.png"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real_open(path, mode, *a, **kw)

    monkeypatch.setattr(builtins, "open", full)
    (tmp_path / "in.json").write_text(json.dumps(GOOD))
    (tmp_path / "state.json").write_text(json.dumps({"balls": SHOT["balls"]}))
    out = str(tmp_path / "pic.png")
    if command == "render":
        args = ["render", "--input", str(tmp_path / "in.json"), "--shot", "s1", "--output", out]
    else:
        args = ["features", "--state", str(tmp_path / "state.json"), "--output", out]
    assert main(args) == 2
    line = one_line(capsys)
    assert f"could not write {out}: No space left on device" in line and ".tmp" not in line
    assert sorted(os.listdir(tmp_path)) == ["in.json", "state.json"]


def test_an_error_naming_a_temporary_file_names_the_users_instead(tmp_path):
    from ninepool_ti.errors import NinepoolError

    target = str(tmp_path / "g.gif")
    with pytest.raises(NinepoolError) as e:
        with outputs.Outputs() as out:
            tmp = out.path(target)
            raise NinepoolError(f"the writer failed on {tmp}")
    assert str(e.value) == f"the writer failed on {target}"
    assert os.listdir(tmp_path) == []


def test_play_checks_its_outputs_and_fps_before_playing(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli, "play_run", lambda *a, **kw: pytest.fail("played"))
    (tmp_path / "g.png").mkdir()
    for args in (
        ["--output", "g.txt"],
        ["--output", "g.gif"],
        ["--output", "h.gif", "--fps", "1000"],
    ):
        args = [str(tmp_path / a) if a.startswith(("g.", "h.")) else a for a in args]
        assert main(["play", *args]) == 2
        line = one_line(capsys)
        if args[-1].endswith("g.gif"):  # the clash is with the PNG beside it: said so
            assert "the summary picture written beside it" in line and "g.png" in line


def test_render_lists_the_ids_a_file_holds(tmp_path, capsys):
    doc = {"table": "9ft", "shots": [dict(SHOT, id=f"s{k}") for k in range(10)]}
    (tmp_path / "in.json").write_text(json.dumps(doc))
    argv = ["render", "--input", str(tmp_path / "in.json"), "--shot", "x"]
    assert main([*argv, "--output", str(tmp_path / "r.png")]) == 2
    line = one_line(capsys)
    assert "no shot with id 'x'" in line and "(its ids: 's0', 's1'" in line and "..." in line


def test_features_state_faults_name_the_file(tmp_path, capsys):
    for doc, says in [
        ({"balls": {"cue": [math.inf, 0.5]}}, "'balls.cue'"),
        ({"balls": SHOT["balls"], "tabel": "9ft"}, "'tabel'"),
        ({"balls": SHOT["balls"], "table": [1]}, "'table'"),
        ([1], "the state must be"),
    ]:
        (tmp_path / "s.json").write_text(json.dumps(doc))
        assert (
            main(
                [
                    "features",
                    "--state",
                    str(tmp_path / "s.json"),
                    "--output",
                    str(tmp_path / "o.png"),
                ]
            )
            == 2
        )
        line = one_line(capsys)
        assert "s.json" in line and says in line, line
        assert "shot" not in line, line  # a state file holds no shots
    assert not (tmp_path / "o.png").exists()


def test_the_python_reader_refuses_odd_values_with_input_errors():
    for doc in (
        _doc(table=[1]),
        _with("id", 10**5000),
        _doc(seed=2**64),
        _with("action.V0", 10**400),
    ):
        with pytest.raises(InputError):
            parse_shots(doc)


def test_numbers_are_checked_together_but_the_first_bad_one_is_named():
    # The sizes of all numbers are checked at once after the file is read; the message still
    # names the first failing value (shot, ball or action field), and good files read exactly.
    good = {"cue": [0.5, 0.5], "3": [0.9, 1.8]}
    shots = [
        {"id": f"s{k}", "balls": dict(good), "action": {"V0": 2, "phi": 90.0 + k}} for k in range(4)
    ]
    batch = parse_shots({"shots": shots})
    np.testing.assert_array_equal(batch.balls[:, 3], [[0.9, 1.8]] * 4)
    np.testing.assert_array_equal(batch.actions[:, :2], [[2.0, 90.0 + k] for k in range(4)])
    assert batch.on_table[:, [0, 3]].all() and batch.on_table.sum() == 8
    for fld, value, says in (
        ("balls.3", [0.9, 1e7], "shot 's2', field 'balls.3': must be a finite number"),
        ("balls.cue", [float("nan"), 0.5], "shot 's2', field 'balls.cue': must be a finite"),
        ("action.phi", 10**400, "shot 's2', field 'action.phi': must be a finite number"),
        ("action.V0", float("inf"), "shot 's2', field 'action.V0': must be a finite number"),
    ):
        bad = [dict(s, balls=dict(s["balls"]), action=dict(s["action"])) for s in shots]
        for s in bad[2:]:  # shots s2 and s3: the first is named
            part, key = fld.split(".")
            s[part][key] = value
        with pytest.raises(InputError) as e:
            parse_shots({"shots": bad})
        assert says in str(e.value), str(e.value)


def test_a_command_of_this_package_does_not_import_the_learner(tmp_path):
    # The other packages' commands (learn's train) are named in the usage but imported only
    # when asked for: simulate must not pay torch's import (1.5 s) before its first shot.
    import subprocess
    import sys

    src = tmp_path / "s.json"
    src.write_text(json.dumps(_doc()))
    argv = ["simulate", "--input", str(src), "--output", str(tmp_path / "o.json")]
    code = (
        "import sys; from ninepool_ti.cli import main; "
        f"rc = main({argv!r}); print(rc, 'torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split()[-2:] == ["0", "False"], out.stdout + out.stderr
    usage = subprocess.run(
        [sys.executable, "-m", "ninepool_ti", "simulate", "--help"], capture_output=True, text=True
    )
    assert usage.returncode == 0 and "--input" in usage.stdout
    full = subprocess.run(
        [sys.executable, "-m", "ninepool_ti", "--help"], capture_output=True, text=True
    )
    assert "train" in full.stdout
