"""train.async_updates: the Adam steps in a spawned learner process beside self-play."""

import json
import os
import shutil
import signal

import numpy as np
import pytest
import torch

from learn import config as C
from learn.async_learner import LearnerProcessExited
from learn.learner import read_checkpoint
from learn.nets import build_net
from learn.train import train
from ninepool_ti import ConfigError

SMOKE = C.find("smoke")


def _cfg(*overrides):
    # "normal" priority: on a loaded 2-core test machine an idle-priority learner may get no
    # cycles at all, and these tests are about what it does with them.
    return C.load(SMOKE, ["train.async_updates=true", "train.learner_priority=normal", *overrides])


def _rows(d):
    with open(os.path.join(d, "metrics.jsonl")) as f:
        return [json.loads(line) for line in f]


@pytest.fixture(scope="module")
def async_run(tmp_path_factory):
    d = str(tmp_path_factory.mktemp("async"))
    # Enough iterations that the learner process (a few seconds to start) steps while
    # self-play still plays; 2 steps an iteration, so the cap is reached and can be checked.
    cfg = _cfg("train.iterations=40", "train.updates_per_iteration=2")
    return d, cfg, train(cfg, d, progress=False, final_eval=False)


def test_the_learner_process_steps_while_selfplay_plays_and_takes_its_weights(async_run):
    d, cfg, s = async_run
    rows = _rows(d)
    assert s["iterations"] == 40 and s["games"] == 40 * cfg.selfplay.games_per_iteration
    # Steps came back during the run, not only at the end: self-play played later iterations
    # with the learner's weights, and the rows that brought them carry their losses.
    mid = [r for r in rows[:-1] if r["updates"] > 0]
    assert mid and any("losses/loss_total" in r for r in mid)
    counts = [r["updates"] for r in rows]
    assert counts == sorted(counts)
    # Never more steps than the synchronous loop would take: updates_per_iteration for each
    # iteration once the replay holds warmup_tuples.
    warm = sum(1 for r in rows if r["tuples"] >= cfg.train.warmup_tuples)
    assert 0 < s["updates"] <= cfg.train.updates_per_iteration * warm
    # The log ends where the summary does: the steps the learner's final state brought after
    # the last iteration's row are in a closing row of that iteration, the last row.
    assert rows[-1]["updates"] == s["updates"]
    closing = [i for i, r in enumerate(rows) if r.get("closing")]
    assert closing in ([], [len(rows) - 1])
    if closing:
        assert rows[-1]["iteration"] == rows[-2]["iteration"] == 40
        assert rows[-1]["updates"] > rows[-2]["updates"]


def test_the_last_checkpoint_holds_the_learners_final_state(async_run):
    d, cfg, s = async_run
    ck = read_checkpoint(os.path.join(d, "ckpt.pt"))
    assert ck["learner"]["steps"] == s["updates"]
    assert int(ck["extra"]["replay"]["total_added"]) == s["tuples"]
    assert ck["extra"]["counters"]["games"] == s["games"]
    # The weights are trained ones: not the seed's initialisation.
    torch.manual_seed(cfg.train.seed)
    init = build_net(cfg.net).state_dict()
    trained = ck["learner"]["net"]
    assert any(not torch.equal(init[k], trained[k]) for k in init)
    # The replay the training process kept is the one the learner trained on: every tuple.
    ids = np.asarray(ck["extra"]["replay"]["tuple_id"])
    assert np.array_equal(ids, np.arange(s["tuples"] - len(ids), s["tuples"]))


def test_an_async_run_resumes_from_its_checkpoint(async_run, tmp_path):
    d, cfg, s = async_run
    run = str(tmp_path / "run")
    shutil.copytree(d, run)
    more = _cfg("train.iterations=46", "train.updates_per_iteration=2")
    s2 = train(more, run, resume=True, progress=False, final_eval=False)
    assert s2["iterations"] == 46 and s2["games"] == s["games"] + 6 * 3
    assert s2["tuples"] > s["tuples"] and s2["updates"] >= s["updates"]
    rows = _rows(run)
    # One row an iteration, and each run's closing row (if its learner's final state brought
    # steps) after its last.
    assert [r["iteration"] for r in rows if not r.get("closing")] == list(range(1, 47))
    assert {r["iteration"] for r in rows if r.get("closing")} <= {40, 46}
    assert next(r for r in rows if r["iteration"] == 41)["resumed_from"] == 40
    assert rows[-1]["updates"] == s2["updates"]


def test_the_final_state_keeps_the_losses_of_both_snapshots_it_applies(monkeypatch):
    """``final`` applies two snapshots (the one asked for, then the last); the closing row
    averages the losses of every step they brought, not the second's alone."""
    from learn.async_learner import AsyncUpdates

    up = object.__new__(AsyncUpdates)  # no process: refresh and close stand in
    snaps = iter([[{"loss_total": 1.0}], [{"loss_total": 3.0}, {"loss_total": 5.0}]])

    def refresh(wait=False, ask_next=True, timeout=0.0):
        up.losses = next(snaps)
        return True

    monkeypatch.setattr(up, "refresh", refresh)
    monkeypatch.setattr(up, "close", lambda: None)
    up.losses = []
    up.final()
    assert [x["loss_total"] for x in up.take_losses()] == [1.0, 3.0, 5.0]


def test_the_closing_row_goes_to_the_log_and_tensorboard_only_when_steps_came(tmp_path):
    from learn.run import Run

    run = Run(C.load(SMOKE), str(tmp_path / "r"))

    class Taken:
        losses = [{"loss_total": 2.0}, {"loss_total": 4.0}]

        def take_losses(self):
            out, self.losses = self.losses, []
            return out

    scalars = []
    run.tb = type("TB", (), {"add_scalar": lambda self, *a: scalars.append(a)})()
    run.updates, run.history = Taken(), [{"iteration": 0, "updates": 0}]
    run.closing_row()  # no step since the last row: nothing
    assert _rows(tmp_path / "r") == [] and not scalars
    run.updates.losses = [{"loss_total": 2.0}, {"loss_total": 4.0}]
    run.learner.steps = 2
    run.closing_row()
    (row,) = _rows(tmp_path / "r")
    assert row["closing"] and row["updates"] == 2 and row["losses/loss_total"] == 3.0
    assert scalars == [("losses/loss_total", 3.0, run.iteration)]


def test_a_killed_learner_process_is_one_clear_error(tmp_path):
    cfg = _cfg("train.iterations=400")
    killed = []

    def kill(run, row):
        if row["iteration"] == 3:
            os.kill(run.updates.proc.pid, signal.SIGKILL)
            killed.append(run.updates.proc.pid)

    with pytest.raises(LearnerProcessExited, match="learner process exited.*--resume"):
        train(cfg, str(tmp_path / "run"), progress=False, final_eval=False, on_iteration=kill)
    assert killed
    # The checkpoint before the kill is there to resume from.
    assert os.path.exists(tmp_path / "run" / "ckpt.pt")


def test_async_updates_settings_are_checked_when_the_config_loads():
    with pytest.raises(ConfigError, match="async_updates.*ray"):
        C.load(SMOKE, ["train.async_updates=true", "train.backend=ray"])
    with pytest.raises(ConfigError, match="learner_priority"):
        C.load(SMOKE, ["train.learner_priority=high"])
    with pytest.raises(ConfigError, match="learner_threads"):
        C.load(SMOKE, ["train.learner_threads=0"])


def test_the_last_checkpoint_is_the_final_state_between_checkpoint_intervals(tmp_path):
    # 12 iterations, a checkpoint every 5: the last one is written by the end of the run,
    # with the learner's state as it stopped (not the snapshot of iteration 10).
    cfg = _cfg("train.iterations=12", "train.checkpoint_every=5")
    s = train(cfg, str(tmp_path), progress=False, final_eval=False)
    ck = read_checkpoint(str(tmp_path / "ckpt.pt"))
    assert ck["extra"]["counters"]["iteration"] == 12
    assert ck["learner"]["steps"] == s["updates"]
