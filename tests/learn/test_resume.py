"""``--resume`` keeps its promises: a damaged checkpoint is refused, the checkpoint and the logs
are one commit, a full or read-only disk costs no checkpoint, only the keys of
``config.RESUMABLE`` may change (each change recorded), and every config input is checked
before any work starts, with configs found by name from any folder."""

import errno
import json
import os
import shutil
from pathlib import Path

import pytest
import torch

from learn import config as C
from learn.learner import read_checkpoint, write_checkpoint
from learn.run import Run
from learn.train import train
from ninepool_ti import ConfigError
from ninepool_ti.cli import main

ROOT = Path(__file__).resolve().parents[2]
SMOKE = ROOT / "configs" / "smoke.yaml"
# smoke.yaml, smaller still: an iteration takes a few seconds.
SMALL = [
    "selfplay.games_per_iteration=2",
    "selfplay.max_shots=4",
    "train.updates_per_iteration=4",
]


def _cfg(iterations):
    cfg = C.load(str(SMOKE), SMALL)
    cfg.train.iterations = iterations
    return cfg


def _train(d, iterations, resume=False):
    return train(_cfg(iterations), str(d), resume=resume, progress=False, final_eval=False)


def _rows(path):
    return [json.loads(x) for x in Path(path).read_text().splitlines()]


def _same_rows(a, b):
    """metrics rows equal but for their timings and what a resume adds."""
    skip = ("time/", "charts/", "resumed_from", "config_changes")
    keep = lambda r: {k: v for k, v in r.items() if not k.startswith(skip)}  # noqa: E731
    return [keep(r) for r in a] == [keep(r) for r in b]


def _cli(*argv):
    return main(["train", "--quiet", "--no-eval", *argv])


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    """A run of 3 iterations, left alone: the reference the others are compared with."""
    d = tmp_path_factory.mktemp("ref") / "run"
    _train(d, 3)
    return d


@pytest.fixture(scope="module")
def two(tmp_path_factory):
    """A run of 2 iterations with its checkpoint at 2, copied by the tests that change it."""
    d = tmp_path_factory.mktemp("two") / "run"
    _train(d, 2)
    return d


@pytest.fixture
def run2(two, tmp_path):
    d = tmp_path / "run"
    shutil.copytree(two, d)
    return d


# --- the checkpoint file -------------------------------------------------------------------------


def test_a_damaged_truncated_or_foreign_checkpoint_is_refused_in_one_line(run2, capsys):
    ckpt = run2 / "ckpt.pt"
    good = ckpt.read_bytes()
    assert read_checkpoint(ckpt)["extra"]["counters"]["iteration"] == 2
    flipped = bytearray(good)
    for i in range(64):  # 64 bytes flipped in the middle: tensors, not the header
        flipped[len(good) // 2 + 97 * i] ^= 0xFF
    cases = {
        bytes(flipped): "SHA-256 does not match",
        good[: len(good) // 2]: "truncated",
        b"\x00garbage" * 100: "is not a ninepool checkpoint",
        b"": "is not a ninepool checkpoint",
    }
    for data, message in cases.items():
        ckpt.write_bytes(data)
        with pytest.raises(ConfigError, match=message):
            read_checkpoint(ckpt)
        assert _cli("--run-dir", str(run2), "--resume", "--iterations", "3") == 2
        assert message in _one_line(capsys.readouterr().err)
        assert ckpt.read_bytes() == data  # refused, not overwritten
    from ninepool_ti.agents import get_agent

    ckpt.write_bytes(bytes(flipped))
    with pytest.raises(ConfigError, match="damaged"):
        get_agent("rl", checkpoint=str(ckpt))


def test_a_checkpoint_written_before_checksums_still_reads(tmp_path, run2):
    payload = read_checkpoint(run2 / "ckpt.pt")
    old = tmp_path / "old.pt"
    torch.save(payload, old)  # the format of before: a bare torch.save file
    assert read_checkpoint(old)["learner"]["steps"] == payload["learner"]["steps"]
    new = tmp_path / "new.pt"
    write_checkpoint(new, payload)
    assert new.read_bytes().startswith(b"ninepool-checkpoint 1 sha256=")
    assert oct(new.stat().st_mode & 0o044) == oct(0o044 & ~_umask())  # readable by others


def _umask():
    m = os.umask(0)
    os.umask(m)
    return m


def test_a_full_or_read_only_disk_is_one_line_and_keeps_the_last_checkpoint(run2, monkeypatch):
    ckpt = run2 / "ckpt.pt"
    good = ckpt.read_bytes()
    run = Run(_cfg(2), str(run2), resume=True, log=lambda m: None)
    real_fsync = os.fsync

    def full(fd):  # the disk fills up while the new checkpoint is written
        if ".ckpt.pt-" in os.readlink(f"/proc/self/fd/{fd}"):
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(ConfigError, match="No space left on device; the checkpoint of iteration 2"):
        run.save()
    monkeypatch.setattr(os, "fsync", real_fsync)
    import tempfile

    def read_only(*a, **kw):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkstemp", read_only)
    with pytest.raises(ConfigError, match="Read-only file system"):
        run.save()
    import learn.run

    monkeypatch.setattr(learn.run, "open", read_only, raising=False)
    with pytest.raises(ConfigError, match="metrics.jsonl: Read-only file system"):
        run._append("metrics.jsonl", [{"iteration": 3}])  # the logs say it in one line too
    assert ckpt.read_bytes() == good
    assert not [f for f in os.listdir(run2) if f.endswith(".tmp")]


# --- one commit for the checkpoint and its rows ------------------------------------------------


def _kill_at(monkeypatch, iteration, after_save):
    """Kill the run in ``Run.save`` of ``iteration``: before the file is written, or right
    after it."""
    real = Run.save

    def dying(self):
        if self.iteration == iteration and not after_save:
            raise KeyboardInterrupt
        real(self)
        if self.iteration == iteration:
            raise KeyboardInterrupt

    monkeypatch.setattr(Run, "save", dying)
    return real


@pytest.mark.parametrize("after_save", [False, True])
def test_a_kill_around_the_checkpoint_leaves_no_gap_and_no_duplicate(
    ref, tmp_path, monkeypatch, after_save
):
    d = tmp_path / "cut"
    real = _kill_at(monkeypatch, 2, after_save)
    with pytest.raises(KeyboardInterrupt):
        _train(d, 3)
    monkeypatch.setattr(Run, "save", real)
    # The rows of iteration 2 are on disk either way; only the checkpoint decides.
    assert [r["iteration"] for r in _rows(d / "metrics.jsonl")] == [1, 2]
    notes = []
    run = Run(_cfg(3), str(d), resume=True, log=notes.append)
    assert run.iteration == (2 if after_save else 1)
    assert bool(notes) != after_save  # the rows after the checkpoint are dropped, and said so
    _train(d, 3, resume=True)
    assert _same_rows(_rows(d / "metrics.jsonl"), _rows(ref / "metrics.jsonl"))
    assert (d / "shots.jsonl").read_text() == (ref / "shots.jsonl").read_text()


def test_a_torn_last_row_is_dropped_on_resume_and_said(run2, capsys):
    rows = (run2 / "metrics.jsonl").read_bytes()
    with open(run2 / "metrics.jsonl", "ab") as f:
        f.write(b'{"iteration": 3, "games": 1')  # a kill in the middle of a row
    with open(run2 / "shots.jsonl", "ab") as f:
        f.write(b'{"iteration": 3, "game": 4, "pocket"')
    Run(_cfg(3), str(run2), resume=True)
    err = capsys.readouterr().err
    assert "metrics.jsonl: dropped 1 row(s) written after the checkpoint of iteration 2" in err
    assert "the last one torn" in err
    assert (run2 / "metrics.jsonl").read_bytes() == rows
    # A log that lost rows the checkpoint counted: its torn line goes, and that is said too.
    (run2 / "metrics.jsonl").write_bytes(rows[:-7])
    run = Run(_cfg(3), str(run2), resume=True)
    err = capsys.readouterr().err
    assert "dropped a torn last line" in err and "may be missing" in err
    assert [r["iteration"] for r in run.history] == [1]


# --- what a resume may change -------------------------------------------------------------------


def test_resume_applies_iterations_and_time_budget_and_records_them(ref, run2):
    before = read_checkpoint(run2 / "ckpt.pt")["extra"]["config"]["train"]
    assert before["iterations"] == 2 and before["time_budget_s"] == 0
    assert (
        _cli("--run-dir", str(run2), "--resume", "--iterations", "3", "--time-budget", "900") == 0
    )
    rows = _rows(run2 / "metrics.jsonl")
    assert [r["iteration"] for r in rows] == [1, 2, 3]
    assert rows[2]["resumed_from"] == 2
    assert rows[2]["config_changes"] == {
        "train.iterations": [2, 3],
        "train.time_budget_s": [0.0, 900.0],
    }
    assert _same_rows(rows, _rows(ref / "metrics.jsonl"))
    text = (run2 / "config.yaml").read_text()
    assert (
        "#   2: train.iterations 2 -> 3" in text
        and "#   2: train.time_budget_s 0.0 -> 900.0" in text
    )
    saved = C.load(str(run2 / "config.yaml"))
    assert saved.train.iterations == 3 and saved.train.time_budget_s == 900
    assert json.loads((run2 / "summary.json").read_text())["config_changes"][0]["iteration"] == 2


@pytest.mark.parametrize(
    "change",
    [
        "selfplay.games_per_iteration=5",
        "learner.lr=0.1",
        "train.seed=3",
        "train.replay_capacity=100",
        "net.dense=64",
        "selfplay.noise=none",
    ],
)
def test_resume_refuses_a_change_that_would_alter_the_run(run2, capsys, monkeypatch, change):
    import learn.cli

    monkeypatch.setattr(learn.cli, "train", _no_work)
    before = {f: (run2 / f).read_bytes() for f in os.listdir(run2) if (run2 / f).is_file()}
    assert _cli("--run-dir", str(run2), "--resume", "--set", change) == 2
    key = change.split("=")[0]
    line = _one_line(capsys.readouterr().err)
    assert f"--resume: {key} is " in line and "cannot change" in line
    assert {f: (run2 / f).read_bytes() for f in before} == before


def test_resume_reads_the_runs_config_yaml_and_refuses_its_forbidden_edits(run2, capsys):
    path = run2 / "config.yaml"
    path.write_text(path.read_text().replace("games_per_iteration: 2", "games_per_iteration: 9"))
    assert _cli("--run-dir", str(run2), "--resume") == 2
    assert "selfplay.games_per_iteration is 2 in the run and 9 now" in capsys.readouterr().err


def test_every_resumable_key_names_a_config_field():
    keys = C.flat(C.TrainConfig())
    assert set(C.RESUMABLE) <= set(keys)
    assert "train.seed" not in C.RESUMABLE and "train.replay_capacity" not in C.RESUMABLE


# --- config inputs, before any work ------------------------------------------------------------


def _no_work(*a, **kw):
    raise AssertionError("training started before the inputs were checked")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--config", "DIR"], "is a directory, not a YAML file"),
        (["--config", "nosuch"], "no such file, nor a shipped config (shipped: cpu, finetune"),
        (["--config", "utf16.yaml"], "utf16.yaml is UTF-16 or UTF-32 text; save it as UTF-8"),
        (["--config", "latin1.yaml"], "latin1.yaml is not UTF-8 text (byte 0xe9 at offset 6)"),
        (["--config", "bad.yaml"], "bad.yaml is not valid YAML"),
        (["--config", "empty.yaml"], "empty.yaml holds no settings (empty or comments only)"),
        (["--config", "comments.yaml"], "comments.yaml holds no settings"),
        (["--set", "learner.lr=-1"], "learner.lr must be > 0, got -1"),
        (["--set", "train.iterations=2.5"], "train.iterations must be a whole number, got 2.5"),
        (["--set", "train.eval_games=-2"], "train.eval_games must be >= 0"),
        (["--set", "learner.betas=[0.9, 1.5]"], "learner.betas must be in [0, 1)"),
        (["--set", "selfplay.exploration_macro_eps=.nan"], "must be a finite number"),
        (["--set", "selfplay.noise=fastfizz"], "selfplay.noise: unknown noise model 'fastfizz'"),
        (["--set", "selfplay.noise=fastfiz*-1"], "selfplay.noise: noise scale must be a number in"),
        (["--set", "net.height=100"], "net.height must be 125"),
        (["--set", "train.threads=two"], "train.threads must be a whole number, got 'two'"),
        (["--set", "train.iterations="], "--set train.iterations=: no value after '='"),
        (["--set", "name="], "--set name=: no value after '='"),
        (["--set", "seed=3"], "wants section.key=value (or name=NAME), not 'seed=3'"),
        (["--iterations", "-3"], "--iterations must be 1 or more, not -3"),
        (["--iterations", "0"], "--iterations must be 1 or more, not 0"),
        (["--time-budget", "-5"], "--time-budget must be 0 (none) or more seconds, not -5"),
        (["--time-budget", "nan"], "--time-budget must be 0 (none) or more seconds"),
        (["--fresh", "--resume"], "pick one"),
    ],
)
def test_a_bad_train_input_is_one_line_before_any_work(
    tmp_path, capsys, monkeypatch, argv, message
):
    import learn.cli

    monkeypatch.setattr(learn.cli, "train", _no_work)
    (tmp_path / "DIR").mkdir()
    (tmp_path / "utf16.yaml").write_text("name: x\n", encoding="utf-16")
    (tmp_path / "latin1.yaml").write_bytes("name: \xe9t\xe9\n".encode("latin-1"))
    (tmp_path / "bad.yaml").write_text("name: [x\n")
    (tmp_path / "empty.yaml").write_text("")
    (tmp_path / "comments.yaml").write_text("# train:\n#   iterations: 4\n")
    monkeypatch.chdir(tmp_path)
    if "--config" not in argv:
        argv = ["--config", str(SMOKE), *argv]
    assert _cli("--run-dir", "r", *argv) == 2
    assert message in _one_line(capsys.readouterr().err)
    assert not (tmp_path / "r").exists()


def test_fresh_deletes_only_a_runs_directory(tmp_path, capsys, monkeypatch):
    """Regression: ``--fresh`` deleted whatever --run-dir named (a folder of someone's files,
    or ``.``). It now refuses a non-empty folder without a run's files, in one line, and
    leaves it as it was; a run's folder or an empty one it still starts over."""
    import learn.cli

    monkeypatch.setattr(learn.cli, "train", _no_work)
    mine = tmp_path / "notarun"
    mine.mkdir()
    (mine / "thesis.txt").write_text("years of work")
    assert _cli("--config", str(SMOKE), "--run-dir", str(mine), "--fresh") == 2
    assert "holds files but no run" in _one_line(capsys.readouterr().err)
    assert (mine / "thesis.txt").read_text() == "years of work"
    # Nor does a new run go into it: that run's folder would then be one --fresh deletes.
    assert _cli("--config", str(SMOKE), "--run-dir", str(mine)) == 2
    assert "a new run needs a new or empty folder" in _one_line(capsys.readouterr().err)
    assert os.listdir(mine) == ["thesis.txt"]
    (tmp_path / "empty").mkdir()  # an empty folder is fine
    with pytest.raises(AssertionError, match="training started"):
        _cli("--config", str(SMOKE), "--run-dir", str(tmp_path / "empty"))
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text("name: old\n")
    (run / "old.png").write_text("x")
    with pytest.raises(AssertionError, match="training started"):
        _cli("--config", str(SMOKE), "--run-dir", str(run), "--fresh")
    assert not (run / "old.png").exists()  # the old run was deleted before training


def test_an_impossible_run_dir_is_one_line(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    assert _cli("--config", str(SMOKE), "--run-dir", str(tmp_path / "file" / "run")) == 2
    assert "cannot make --run-dir" in _one_line(capsys.readouterr().err)


def test_a_run_that_fails_before_its_first_checkpoint_leaves_no_folder(
    tmp_path, capsys, monkeypatch
):
    import learn.cli

    def fails(cfg, run_dir, **kw):
        os.makedirs(run_dir, exist_ok=True)  # the command made it already
        (Path(run_dir) / "config.yaml").write_text("name: x\n")
        raise ConfigError("the Ray cluster has 0 CPUs")

    monkeypatch.setattr(learn.cli, "train", fails)
    assert _cli("--config", str(SMOKE), "--run-dir", str(tmp_path / "r")) == 2
    assert "0 CPUs" in _one_line(capsys.readouterr().err)
    assert not (tmp_path / "r").exists()


# --- configs by name, from any folder ---------------------------------------------------------


def test_configs_are_found_by_name_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    names = C.shipped()
    assert {"cpu", "paper", "smoke", "reference"} <= set(names)
    for name in names:
        cfg = C.load(C.find(name))
        assert cfg.name == name
    assert C.find("smoke.yaml") == names["smoke"]
    (tmp_path / "smoke.yaml").write_text("name: mine\n")  # a file of that name wins
    assert C.load(C.find("smoke.yaml")).name == "mine"
    seen = {}

    import learn.cli

    def record(cfg, run_dir, **kw):
        seen["cfg"] = cfg
        return {"iterations": 0, "games": 0, "tuples": 0, "updates": 0, "wall_s": 0.0}

    monkeypatch.setattr(learn.cli, "train", record)
    assert _cli("--config", "paper", "--run-dir", "r") == 0
    assert seen["cfg"].name == "paper" and seen["cfg"].net.dense == 512
    assert _cli("--run-dir", "r2") == 0
    assert seen["cfg"].name == "cpu"  # the default


def test_the_train_help_lists_the_shipped_configs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    assert "cpu, finetune, paper, reference, smoke" in " ".join(capsys.readouterr().out.split())


@pytest.mark.parametrize("more", [[], ["--iterations", "2"], ["--iterations", "1"]])
def test_a_resume_with_nothing_left_to_train_is_refused_untouched(run2, capsys, more):
    # It exited 0 and printed the run's totals as if it had trained ("2 iterations, ... in 5 s").
    before = {f: (run2 / f).read_bytes() for f in os.listdir(run2) if (run2 / f).is_file()}
    assert _cli("--run-dir", str(run2), "--resume", *more) == 2
    line = _one_line(capsys.readouterr().err)
    assert "has run 2 iterations" in line and "nothing left to train" in line
    assert {f: (run2 / f).read_bytes() for f in os.listdir(run2) if (run2 / f).is_file()} == before


def test_set_name_renames_the_run_and_may_change_on_resume():
    # --help lists name among the keys a resume may change, yet --set refused it.
    assert C.apply_overrides({"name": "a"}, ["name=b c"])["name"] == "b c"
    assert "name" in C.RESUMABLE


def test_a_torn_checkpoint_of_before_checksums_says_what_torch_found(tmp_path):
    whole = tmp_path / "whole.pt"
    torch.save({"format": "x", "w": torch.zeros(1000)}, whole)
    torn = tmp_path / "torn.pt"
    torn.write_bytes(whole.read_bytes()[:600])  # a zip file (PK) cut short
    with pytest.raises(
        ConfigError, match=r"cannot read checkpoint .*torn.pt \(damaged\?\): \w+: .+"
    ):
        read_checkpoint(str(torn))


def test_resume_takes_the_saved_torch_rng_state_back_to_the_cpu(run2, monkeypatch):
    """On CUDA, map_location moves every tensor of the checkpoint to the GPU, the saved torch
    RNG state too, and torch.set_rng_state takes a CPU ByteTensor only: resume takes the
    state back to the CPU. (Faked without a GPU: the state comes back as an object that is
    the tensor only through .cpu().)"""
    import learn.run as R

    real = R.read_saved

    class OnDevice:
        def __init__(self, t):
            self.t = t

        def cpu(self):
            return self.t

    def saved(run_dir, map_location="cpu"):
        ck = real(run_dir, map_location)
        ck["extra"]["torch_rng"] = OnDevice(ck["extra"]["torch_rng"])
        return ck

    monkeypatch.setattr(R, "read_saved", saved)
    torch.manual_seed(12345)  # another state: the resume must set the saved one
    Run(_cfg(3), str(run2), resume=True, log=lambda m: None)
    assert torch.equal(torch.get_rng_state(), real(str(run2))["extra"]["torch_rng"])
