"""``ninepool simulate`` / ``render``: the JSON contract and one-line errors for bad input."""

import json
import sys

import pytest

from ninepool_ti.cli import main

GOOD = {
    "table": "9ft",
    "shots": [
        {
            "id": "s1",
            "balls": {
                "cue": [0.8142088491210151, 0.9280092767584445],
                "1": [0.958324269760539, 1.4661977827987471],
            },
            "action": {"V0": 1.5, "phi": 75.00911430765632, "theta": 0.0, "a": 0.0, "b": 0.0},
        },
        {"id": "s2", "balls": {"cue": [0.6, 0.5]}, "action": {"V0": 1.0, "phi": 90.0}},
    ],
}


def run(tmp_path, doc, *extra, raw=None):
    src = tmp_path / "in.json"
    src.write_text(raw if raw is not None else json.dumps(doc))
    out = tmp_path / "out.json"
    code = main(["simulate", "--input", str(src), "--output", str(out), *extra])
    return code, out


def test_good_file_gives_the_documented_summary(tmp_path):
    code, out = run(tmp_path, GOOD, "--trace")
    assert code == 0
    res = json.loads(out.read_text())
    assert res["table"] == "9ft"
    r1, r2 = res["results"]
    assert r1["id"] == "s1" and r1["first_ball_hit"] == "1"
    assert [(p["ball"], p["pocket"]) for p in r1["pocketed"]] == [("1", "rt")]
    assert set(r1["final"]) == {"cue"}
    assert r1["n_events"] > 2 and r1["t_total"] > 1.0
    assert isinstance(r1["rail_after_first_contact"], bool)
    assert r2["first_ball_hit"] is None and r2["cushion_hits"]["cue"] >= 1
    assert len(r1["trace"]["cue"]) > 10


def _shot(**kw):
    s = json.loads(json.dumps(GOOD["shots"][0]))
    for k, v in kw.items():
        if k == "balls":
            s["balls"].update(v)
        else:
            s["action"][k] = v
    return {"shots": [s]}


BAD = [
    ("unknown ball", _shot(balls={"10": [0.5, 0.5]}), "balls.10"),
    ("overlap", _shot(balls={"2": [0.96, 1.48]}), "balls.2"),
    ("off the cloth", _shot(balls={"2": [1.5, 0.5]}), "balls.2"),
    ("inside a cushion", _shot(balls={"2": [0.01, 0.5]}), "balls.2"),
    ("V0 zero", _shot(V0=0.0), "action.V0"),
    ("V0 too fast", _shot(V0=12.0), "action.V0"),
    ("miscue", _shot(a=0.5, b=0.4), "action.a"),
    ("theta negative", _shot(theta=-1.0), "action.theta"),
    ("theta 90", _shot(theta=90.0), "action.theta"),
    ("phi string", _shot(phi="north"), "action.phi"),
    (
        "missing V0",
        {"shots": [{"id": "s1", "balls": {"cue": [0.5, 0.5]}, "action": {"phi": 1}}]},
        "action.V0",
    ),
]


@pytest.mark.parametrize("name,doc,field", BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_one_line_exit_2_and_no_output(tmp_path, capsys, name, doc, field):
    code, out = run(tmp_path, doc)
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert not out.exists()
    assert len(err.splitlines()) == 1
    assert "'s1'" in err and field in err


@pytest.mark.parametrize(
    "raw",
    [
        '{"shots": [',
        '{"shots": [{"id": "s1", "balls": {"cue": [NaN, 0.5]}, "action": {"V0": 1, "phi": 0}}]}',
    ],
)
def test_malformed_json_and_nan(tmp_path, capsys, raw):
    code, out = run(tmp_path, None, raw=raw)
    err = capsys.readouterr().err.strip()
    assert code == 2 and not out.exists() and len(err.splitlines()) == 1


def test_touching_balls_are_accepted(tmp_path):
    doc = _shot(balls={"2": [0.958324269760539 + 2 * 0.028575 + 3e-6, 1.4661977827987471]})
    assert run(tmp_path, doc)[0] == 0
    doc = _shot(balls={"2": [0.958324269760539 + 2 * 0.028575, 1.4661977827987471]})
    assert run(tmp_path, doc)[0] == 0


def test_render_writes_a_png(tmp_path):
    src = tmp_path / "in.json"
    src.write_text(json.dumps(GOOD))
    png = tmp_path / "shot.png"
    assert main(["render", "--input", str(src), "--shot", "s1", "--output", str(png)]) == 0
    import cv2

    img = cv2.imread(str(png))
    assert img is not None and img.shape[0] > img.shape[1] > 200
    assert main(["render", "--input", str(src), "--shot", "nope", "--output", str(png)]) == 2


def test_help_explains_units(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    out = capsys.readouterr().out
    assert "m/s" in out and "degrees" in out and "fractions of R" in out


@pytest.mark.parametrize("noise", [None, "none"])
def test_a_seed_without_noise_is_refused_not_ignored(tmp_path, capsys, noise):
    doc = json.loads(json.dumps(GOOD))
    doc["seed"] = 3
    if noise:
        doc["noise"] = noise
    code, _ = run(tmp_path, doc)
    err = capsys.readouterr().err.strip()
    assert code == 2 and "field 'seed': seeds the execution noise, and the file has none" in err
    assert len(err.splitlines()) == 1


def test_noise_and_seed_in_the_file_perturb_reproducibly(tmp_path, capsys):
    doc = json.loads(json.dumps(GOOD))
    doc["noise"], doc["seed"] = "fastfiz", 3
    code, out = run(tmp_path, doc)
    assert code == 0
    a = json.loads(out.read_text())["results"][0]
    played = a["action_played"]
    assert played["V0"] != 1.5 and abs(played["phi"] - 75.00911430765632) < 1.0
    code, out2 = run(tmp_path, doc)
    assert json.loads(out2.read_text())["results"][0] == a
    doc["seed"] = 4
    code, out3 = run(tmp_path, doc)
    assert json.loads(out3.read_text())["results"][0]["action_played"] != played
    doc["noise"] = "wobbly"
    code, out4 = run(tmp_path, doc)
    assert code == 2 and "noise" in capsys.readouterr().err


def test_rules_verdict_with_context(tmp_path, capsys):
    doc = json.loads(json.dumps(GOOD))
    doc["shots"] = doc["shots"][:1]
    doc["shots"][0]["context"] = {"break": False, "fouls_in_a_row": 2}
    code, out = run(tmp_path, doc, "--rules", "nine-ball")
    assert code == 0
    v = json.loads(out.read_text())["results"][0]["verdict"]
    assert v == {
        "legal": True,
        "foul": None,
        "continues": True,
        "game_over": False,
        "winner": None,
        "ball_in_hand": False,
        "spot_nine": False,
    }
    # Judged as a break, potting the 1 without four rails is still legal (a ball dropped).
    doc["shots"][0]["context"] = {"break": True}
    code, out = run(tmp_path, doc, "--rules", "nine-ball")
    assert json.loads(out.read_text())["results"][0]["verdict"]["legal"] is True
    # A shot with no object ball cannot be judged: a one-line error naming it.
    out.unlink()
    code, out = run(tmp_path, GOOD, "--rules", "nine-ball")
    err = capsys.readouterr().err
    assert code == 2 and "'s2'" in err and not out.exists()


@pytest.mark.parametrize(
    "cmd", [[], ["simulate"], ["render"], ["eval"], ["play"], ["features"], ["train"]]
)
def test_every_help_page_renders(capsys, cmd):
    with pytest.raises(SystemExit) as e:
        main([*cmd, "--help"])
    assert e.value.code == 0
    assert "usage: ninepool" in capsys.readouterr().out


def test_subcommand_descriptions_print_percent_signs_once(capsys):
    with pytest.raises(SystemExit):
        main(["eval", "--help"])
    out = capsys.readouterr().out
    assert "its 95% interval" in out and "%%" not in out


def test_no_progress_bar_when_stderr_is_not_a_terminal(tmp_path, capsys):
    code, out = run(tmp_path, GOOD)
    assert code == 0 and out.exists()
    assert capsys.readouterr().err == ""


def test_a_progress_bar_on_a_terminal(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    code, _ = run(tmp_path, GOOD)
    assert code == 0
    assert "simulate" in capsys.readouterr().err


@pytest.mark.parametrize("cmd", ["eval", "play", "fit-value"])
def test_help_gives_the_defaults_a_user_would_otherwise_guess(capsys, cmd):
    """Every option of eval, play and fit-value has a help line, and the player, seed and
    table say their defaults."""
    import argparse

    from ninepool_ti.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    page = sub.choices[cmd]
    for action in page._actions:
        assert action.help, (cmd, action.option_strings)
    helps = {a.dest: a.help for a in page._actions}
    for dest in ("agent", "seed", "table"):
        assert f"({page.get_default(dest)})" in helps[dest], (cmd, dest)
