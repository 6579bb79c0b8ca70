"""The ray backend on a local Ray cluster (``ray.init(num_cpus=2)``): the same run as the local
backend for the same seed and worker count, and faults that lose nothing and count nothing twice:
a self-play worker SIGKILLed mid-game, and the learner SIGKILLed mid-iteration."""

import json
import os
import signal
import threading
from pathlib import Path

import numpy as np
import pytest
import torch

ray = pytest.importorskip("ray")

from learn import config as C  # noqa: E402
from learn import ray_backend  # noqa: E402
from learn.learner import read_checkpoint  # noqa: E402
from learn.nets import build_net  # noqa: E402
from learn.selfplay import SelfPlay  # noqa: E402
from learn.train import train  # noqa: E402

SMOKE = Path(__file__).resolve().parents[2] / "configs" / "smoke.yaml"


@pytest.fixture(scope="module", autouse=True)
def cluster():
    ray_backend.connect(num_cpus=2)
    yield
    ray.shutdown()


def _cfg(backend, workers=2, iterations=3):
    cfg = C.load(str(SMOKE))
    cfg.train.backend = backend
    cfg.train.iterations = iterations
    cfg.selfplay.workers = workers
    return cfg


def _state(d):
    ck = read_checkpoint(Path(d) / "ckpt.pt")
    return ck, ck["extra"]["replay"]


def _same_run(a, b):
    ck_a, rep_a = _state(a)
    ck_b, rep_b = _state(b)
    assert ck_a["extra"]["counters"]["games"] == ck_b["extra"]["counters"]["games"]
    assert int(rep_a["total_added"]) == int(rep_b["total_added"]) > 0
    for k in rep_a:
        assert np.array_equal(np.asarray(rep_a[k]), np.asarray(rep_b[k])), k
    for k, v in ck_a["learner"]["net"].items():
        assert torch.equal(v, ck_b["learner"]["net"][k]), k


def _tuples(logs):
    return [(lg.game_id, len(lg.transitions), lg.pocketed, lg.run_out) for lg in logs] + [
        (t.game_id, t.macro.name, t.micro.tobytes(), t.next_balls.tobytes())
        for lg in logs
        for t in lg.transitions
    ]


def test_ray_and_local_backends_make_the_same_run(tmp_path):
    local, on_ray = tmp_path / "local", tmp_path / "ray"
    train(_cfg("local"), str(local), progress=False, final_eval=False)
    s = train(_cfg("ray"), str(on_ray), progress=False, final_eval=False)
    assert s["backend"] == "ray" and s["learner_restarts"] == 0
    _same_run(local, on_ray)
    rows = [json.loads(x) for x in (on_ray / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [1, 2, 3]
    assert all(r["faults/worker_restarts"] == 0 for r in rows)


def test_a_worker_killed_mid_game_loses_only_that_game():
    cfg = _cfg("ray")
    cfg.selfplay.max_shots = 3
    torch.manual_seed(0)
    net = build_net(cfg.net)
    ids = list(range(6))
    ref = SelfPlay(cfg, net).play(ids, seed=5)  # in-process, no faults

    sp = ray_backend.RaySelfPlay(cfg, net, workers=2)
    killed = []

    def kill_once(sp_, log):
        # Kill a worker mid-game (the one that returned has just been given its next game).
        if killed:
            return
        i = next(i for i, g in sp_.busy.items() if g != log.game_id)
        before = sp_.pids()
        os.kill(before[i], signal.SIGKILL)
        killed.append((i, sp_.busy[i], before[i]))

    try:
        logs = sp.play(ids, seed=5, on_result=kill_once)
        assert killed and sp.restarts == 1
        i, game, pid = killed[0]
        assert sp.pids()[i] != pid  # a new process took the dead one's place
        assert [lg.game_id for lg in logs] == ids  # every game once, none twice
        assert _tuples(logs) == _tuples(ref)  # the replayed game is the same game
        again = sp.play(ids, seed=5)  # the restarted actor works on
        assert _tuples(again) == _tuples(ref) and sp.restarts == 1
    finally:
        sp.close()


def test_a_killed_learner_resumes_from_its_checkpoint(tmp_path):
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    train(_cfg("local", iterations=4), str(ref), progress=False, final_eval=False)
    fired = []

    def kill_learner_soon(trainer, row):
        # After iteration 2, SIGKILL the learner while it plays iteration 3.
        if row["iteration"] == 2 and not fired:
            pid = trainer.learner_pid()
            fired.append(pid)
            threading.Timer(0.3, os.kill, (pid, signal.SIGKILL)).start()

    s = train(
        _cfg("ray", iterations=4),
        str(cut),
        progress=False,
        final_eval=False,
        on_iteration=kill_learner_soon,
    )
    assert fired and s["learner_restarts"] == 1
    _same_run(ref, cut)
    rows = [json.loads(x) for x in (cut / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [1, 2, 3, 4]
    assert rows[-1]["faults/learner_restarts"] == 1


def test_the_cli_trains_on_ray(tmp_path, capsys):
    from ninepool_ti.cli import main

    run = tmp_path / "cli"
    argv = ["train", "--config", str(SMOKE), "--run-dir", str(run), "--backend", "ray"]
    rc = main([*argv, "--workers", "1", "--iterations", "1", "--no-eval", "--quiet"])
    assert rc == 0, capsys.readouterr().err
    summary = json.loads((run / "summary.json").read_text())
    assert summary["backend"] == "ray" and summary["games"] == 3
    assert "3 games" in capsys.readouterr().out


def test_more_workers_than_the_cluster_has_cpus_is_a_clear_error():
    from ninepool_ti import ConfigError

    cfg = _cfg("ray", workers=3)  # the test cluster has 2 CPUs
    with pytest.raises(ConfigError, match="need 3 CPUs; the Ray cluster has 2"):
        ray_backend.RaySelfPlay(cfg, build_net(cfg.net), workers=3)
