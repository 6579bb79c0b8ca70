"""The training loop on configs/smoke.yaml: losses fall, checkpoints reload and play, and a run
killed at any moment resumes with no lost game and no duplicated tuple."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from learn import config as C
from learn.learner import read_checkpoint
from learn.train import Run, train
from ninepool_ti import ConfigError

SMOKE = Path(__file__).resolve().parents[2] / "configs" / "smoke.yaml"


def _cfg(**train_kw):
    cfg = C.load(str(SMOKE))
    for k, v in train_kw.items():
        setattr(cfg.train, k, v)
    return cfg


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("smoke")
    cfg = _cfg(iterations=6)
    summary = train(cfg, str(d), progress=False, final_eval=False)
    return d, summary


def test_every_config_loads_and_unknown_keys_are_named(tmp_path):
    for name in ("paper", "cpu", "smoke"):
        C.load(str(SMOKE.parent / f"{name}.yaml"))
    paper = C.load(str(SMOKE.parent / "paper.yaml"))
    assert paper.net.channels == (64, 64, 128, 128, 256, 256) and paper.net.dense == 512
    assert paper.learner.lr == 1e-4 and paper.learner.batch == 32
    assert paper.search.alpha == 0.95 and paper.search.max_steps == 200
    assert paper.train.replay_capacity == 200_000
    bad = tmp_path / "bad.yaml"
    bad.write_text("train:\n  iteratons: 3\n")
    with pytest.raises(ConfigError, match="train.iteratons"):
        C.load(str(bad))
    bad.write_text("trian:\n  iterations: 3\n")
    with pytest.raises(ConfigError, match="trian"):
        C.load(str(bad))
    bad.write_text("train:\n  iterations: many\n")
    with pytest.raises(ConfigError, match="train.iterations"):
        C.load(str(bad))


def test_smoke_run_writes_the_run_directory_and_losses_fall(smoke_run):
    d, summary = smoke_run
    for f in (
        "config.yaml",
        "metrics.jsonl",
        "ckpt.pt",
        "losses.png",
        "actions.png",
        "shots.jsonl",
        "summary.json",
    ):
        assert (d / f).exists(), f
    rows = [json.loads(x) for x in (d / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == list(range(1, 7))
    assert rows[-1]["games"] == 18 and summary["games"] == 18
    losses = [r["losses/loss_total"] for r in rows if "losses/loss_total" in r]
    assert len(losses) >= 5
    assert np.mean(losses[-2:]) < np.mean(losses[:2])


def test_the_checkpoint_reloads_and_plays(smoke_run):
    d, _ = smoke_run
    from ninepool_ti.agents import get_agent
    from ninepool_ti.game.runout import evaluate

    agent = get_agent("rl", checkpoint=str(d / "ckpt.pt"))
    res = evaluate(agent, games=2, seed=5, progress=False, agent_name="rl")
    assert res["games"] == 2 and res["shots"] >= 2
    with pytest.raises(ConfigError):
        get_agent("rl", checkpoint=str(d / "missing.pt"))


def _state(d):
    ck = read_checkpoint(d / "ckpt.pt")
    rep = ck["extra"]["replay"]
    return ck, rep


def test_a_killed_run_resumes_without_losing_or_repeating_tuples(tmp_path, monkeypatch):
    ref = tmp_path / "ref"
    train(_cfg(iterations=4), str(ref), progress=False, final_eval=False)
    # The same run killed during iteration 3, after its self-play but before its checkpoint.
    cut = tmp_path / "cut"
    calls = {"n": 0}
    real_commit = Run.commit

    def dying_commit(self):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        real_commit(self)

    monkeypatch.setattr(Run, "commit", dying_commit)
    with pytest.raises(KeyboardInterrupt):
        train(_cfg(iterations=4), str(cut), progress=False, final_eval=False)
    monkeypatch.setattr(Run, "commit", real_commit)
    assert len((cut / "metrics.jsonl").read_text().splitlines()) == 2
    train(_cfg(iterations=4), str(cut), resume=True, progress=False, final_eval=False)
    ck_a, rep_a = _state(ref)
    ck_b, rep_b = _state(cut)
    assert ck_a["extra"]["counters"]["games"] == ck_b["extra"]["counters"]["games"] == 12
    assert int(rep_a["total_added"]) == int(rep_b["total_added"])
    for k in rep_a:
        assert np.array_equal(np.asarray(rep_a[k]), np.asarray(rep_b[k])), k
    for k, v in ck_a["learner"]["net"].items():
        assert torch.allclose(v, ck_b["learner"]["net"][k], atol=1e-6), k
    rows = [json.loads(x) for x in (cut / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [1, 2, 3, 4]


def test_spawned_workers_play_the_same_games_as_the_trainer(tmp_path):
    # Game g is a function of (seed, g, weights): one spawned worker or none, same tuples.
    local, spawned = tmp_path / "local", tmp_path / "spawned"
    train(_cfg(iterations=1), str(local), progress=False, final_eval=False)
    cfg = _cfg(iterations=1)
    cfg.selfplay.workers = 1
    train(cfg, str(spawned), progress=False, final_eval=False)
    _, a = _state(local)
    _, b = _state(spawned)
    for k in ("balls", "micro", "reward", "next_balls", "terminal", "game_id"):
        assert np.array_equal(np.asarray(a[k]), np.asarray(b[k])), k


def test_games_side_by_side_give_the_trainer_the_same_tuples(tmp_path, monkeypatch):
    # With the Q at the prior (no float32 network pass on next states) the merged searches
    # are exact: the replay after an iteration is the one of games played one by one.
    import learn.selfplay as selfplay

    batches = []
    real = selfplay.play_runs

    def spy(agent, games, *args, **kw):
        batches.append(len(list(games)))
        return real(agent, games, *args, **kw)

    monkeypatch.setattr(selfplay, "play_runs", spy)
    runs = {}
    for name, side in (("alone", 1), ("together", 3)):
        cfg = _cfg(iterations=2)
        cfg.net.q_residual, cfg.net.q_residual_scale = True, 0.0
        cfg.selfplay.noise = "fastfiz"
        cfg.selfplay.replay_tuples = 2
        cfg.selfplay.side_by_side = side
        train(cfg, str(tmp_path / name), progress=False, final_eval=False)
        runs[name] = _state(tmp_path / name)[1]
    assert batches == [3, 3]  # the second run played its iterations side by side
    a, b = runs["alone"], runs["together"]
    assert len(np.asarray(a["reward"])) > 6  # replay tuples besides the shots played
    for k in ("balls", "micro", "reward", "next_balls", "terminal", "game_id"):
        assert np.array_equal(np.asarray(a[k]), np.asarray(b[k])), k


def test_side_by_side_must_be_at_least_one():
    with pytest.raises(ConfigError, match="selfplay.side_by_side"):
        C.load(str(SMOKE), ["selfplay.side_by_side=0"])


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--address", "auto"], "--address is for --backend ray"),
        (["--workers", "-1"], "--workers must be 0 or more"),
        (["--set", "train.backend=spark"], "train.backend must be one of"),
        (["--set", "train.device=gpu"], "train.device must be one of"),
        (["--set", "selfplay.explore=150"], "selfplay.explore must be in [0, 100]"),
        (["--set", "learner.batch=1000000000000"], "learner.batch must be in [1, 65536]"),
        (
            ["--set", "learner.batch=5000", "--set", "train.replay_capacity=4000"],
            "must not exceed train.replay_capacity (4000)",
        ),
        (["--set", "train.replay_capacity=100000000000000"], "train.replay_capacity must be in"),
        (["--set", "train.seed=18446744073709551616"], "train.seed must be in [0, 2**64)"),
        (["--set", "train.eval_seed=-1"], "train.eval_seed must be in [0, 2**64)"),
        (["--set", "net.dense=1000000000000"], "net.dense must be in [1, 65536]"),
        (
            ["--set", "net.dense=65536", "--set", "net.channels=[64,64,128,128,256,256]"],
            "the dense layer would hold",
        ),
        (
            ["--set", "net.kernels=[200,7,5,5,3,3]"],
            "net.kernels[0] is 200, larger than the 125 x 62",
        ),
        (
            ["--set", "net.strides=[100,100,100,100,100,100]"],
            "net.strides[0] is 100, above its kernel",
        ),
        (["--set", "net.q_residual_form=affine"], "net.q_residual_form must be one of"),
        (["--set", "learner.bootstrap=mc"], "learner.bootstrap must be one of"),
        (["--set", "selfplay.value=nofile.json"], "selfplay.value: no such"),
        (
            ["--set", "learner.bootstrap=value", "--set", "learner.value=nofile.json"],
            "learner.value: no such",
        ),
    ],
)
def test_train_cli_names_a_bad_backend_setting(tmp_path, capsys, extra, message):
    from ninepool_ti.cli import main

    rc = main(["train", "--config", str(SMOKE), "--run-dir", str(tmp_path / "r"), *extra])
    assert rc == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_the_ray_backend_without_ray_says_how_to_install_it(monkeypatch):
    import sys

    from learn import ray_backend

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ConfigError, match=r"pip install 'ninepool\[ray\]'"):
        ray_backend.connect()


def test_an_unreachable_ray_address_is_one_line_at_once(tmp_path, capsys, monkeypatch):
    """ray.init retried a closed address for minutes, printing only its own warnings: the
    address is probed first, and a malformed one is refused before Ray is asked."""
    import socket

    pytest.importorskip("ray")
    from learn import ray_backend
    from ninepool_ti.cli import main

    with socket.socket() as s:  # a port that was free a moment ago: nothing listens there
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setattr("ray.init", lambda *a, **kw: pytest.fail("ray.init was called"))
    monkeypatch.setattr("ray.is_initialized", lambda: False)
    for address, says in [
        (f"127.0.0.1:{port}", f"cannot reach the Ray cluster at '127.0.0.1:{port}'"),
        (f"ray://127.0.0.1:{port}", "cannot reach the Ray cluster at 'ray://127.0.0.1"),
        ("nohost", "give host:port, ray://host:port or auto"),
        ("host:0", "give host:port"),
        ("host:http", "give host:port"),
    ]:
        argv = ["--backend", "ray", "--address", address, "--run-dir", str(tmp_path / "r")]
        assert main(["train", "--config", str(SMOKE), *argv]) == 2
        err = capsys.readouterr().err
        assert says in err and len(err.strip().splitlines()) == 1, err
        assert not (tmp_path / "r").exists()
    with socket.socket() as s:  # something listens: the probe lets Ray try
        s.bind(("127.0.0.1", 0))
        s.listen()
        ray_backend._check_reachable(f"127.0.0.1:{s.getsockname()[1]}")
    ray_backend._check_reachable("auto")  # Ray's to resolve


def test_the_rl_agent_adds_sweep_macros_when_its_config_says_so():
    from learn.agent import RLAgent
    from learn.nets import build_net
    from ninepool_ti import make_table
    from ninepool_ti.game.runout import random_break

    table = make_table("9ft")
    state, _ = random_break(np.random.default_rng([7, 59]), table, False)  # a snooker (test_escape)
    cfg = _cfg()
    cfg.search = dataclasses.replace(cfg.search, max_trials=4)
    net = build_net(cfg.net).eval()
    for sweep in (False, True):
        cfg.selfplay.sweep = sweep
        agent = RLAgent.from_config(net, cfg)
        d, game = agent.plan(state, table, np.random.default_rng(0))
        kinds = {m.kind for m in game.macros(d.state)}
        assert ("sweep" in kinds) == sweep and "safe" in kinds


def test_the_progress_bar_runs_to_whichever_ends_the_run_first(tmp_path, capsys):
    """A run with a time budget shows the share of the budget spent, not 1 of 10,000
    iterations and an ETA of days; one without shows its iterations."""
    from learn.run import _done

    cfg = C.load(str(SMOKE))
    tc = cfg.train
    tc.iterations, tc.time_budget_s = 10_000, 60.0
    assert _done(tc, 9, 30.0) == 50.0  # time binds
    assert _done(tc, 9_000, 30.0) == 90.0  # iterations bind
    assert _done(tc, 9, 600.0) == 100.0  # past the budget: full, never more
    tc.time_budget_s = 0.0
    assert _done(tc, 2_500, 1e6) == 25.0
    cfg.train.iterations = 1
    cfg.selfplay.games_per_iteration, cfg.selfplay.max_shots = 2, 4
    train(cfg, str(tmp_path / "r"), progress=True, final_eval=False)
    err = capsys.readouterr().err
    assert "100%" in err and "it=1/1" in err, err


def test_a_run_with_no_evaluation_games_writes_no_evaluation(tmp_path, capsys):
    """train.eval_games = 0 (the reference and finetune configs): no eval_final.json/png of
    0 games (it drew an empty chart headed 0.0% [0.0%, 100.0%]) and no held-out line."""
    from ninepool_ti.cli import main

    d = tmp_path / "r"
    argv = ["train", "--config", str(SMOKE), "--run-dir", str(d), "--quiet", "--iterations", "1"]
    sets = ["train.eval_games=0", "train.eval_every=1", "selfplay.games_per_iteration=2"]
    assert main([*argv, *[x for s in sets for x in ("--set", s)]]) == 0
    out = capsys.readouterr().out
    assert "held-out" not in out and "1 iteration, " in out
    assert not list(d.glob("eval_*"))
    assert "eval" not in json.loads((d / "summary.json").read_text())
    assert main([*argv[:-1], "1", "--fresh", "--set", "selfplay.games_per_iteration=2"]) == 0
    assert "held-out run-out" in capsys.readouterr().out and (d / "eval_final.png").exists()


@pytest.mark.parametrize("halving", [0, 2])
def test_the_runs_mcts_baseline_halves_its_replays_as_the_runs_search_does(
    tmp_path, monkeypatch, halving
):
    """train.compare_mcts: mcts on the same games, with the config's robust_halving (mcts's
    own default under noise would halve where cpu.yaml's rl does not) and the straight-in rule
    for ball in hand (mcts's own default under noise searches it; the run's rl does not)."""
    import learn.run

    made = []
    real = learn.run.mcts_like

    def recording(cfg):
        made.append(real(cfg))
        return made[-1]

    monkeypatch.setattr(learn.run, "mcts_like", recording)
    cfg = _cfg()
    cfg.train.iterations, cfg.train.eval_games, cfg.train.compare_mcts = 1, 1, True
    cfg.selfplay.games_per_iteration, cfg.selfplay.noise = 1, "fastfiz"
    cfg.search = dataclasses.replace(cfg.search, robust_halving=halving)
    s = train(cfg, str(tmp_path / "r"), progress=False, final_eval=True)
    (mcts,) = made
    assert mcts.name == "mcts" and mcts.game_noise is not None
    assert mcts.config.robust_halving == halving
    assert mcts.placement == 0  # placed as the run's rl places (self-play's straight-in rule)
    assert "mcts" in json.loads((tmp_path / "r" / "eval_final.json").read_text())
    assert s["eval"]["games"] == 1


def test_the_progress_bar_keeps_the_latest_loss_through_rows_without_one(capsys):
    """With train.async_updates an iteration whose steps have not come back has no loss: the
    bar keeps showing the latest one instead of nan."""
    from learn.run import loop

    cfg = C.load(str(SMOKE))
    cfg.train.iterations = 3
    rows = iter(
        [
            {"iteration": 1, "games": 3, "tuples": 5, "losses/loss_total": 0.5},
            {"iteration": 2, "games": 6, "tuples": 9},
            {"iteration": 3, "games": 9, "tuples": 12, "losses/loss_total": 0.25},
        ]
    )

    def step():
        row = next(rows)
        row["charts/games_per_hour"] = 1.0
        return row, row["games"], 0

    loop(cfg, 0, step, True, None, None)
    err = capsys.readouterr().err.replace("\r", "\n")
    shown = [part.split(",")[0] for part in err.split("loss=")[1:]]
    assert "nan" not in shown and shown[-1] == "0.250" and "0.500" in shown, err
