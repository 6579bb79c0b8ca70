"""Weights files: a checkpoint becomes the few-MB file that ships, which plays as the
checkpoint does, refuses damage, and is what ``--agent rl`` loads by default."""

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from learn import config as C
from learn import weights
from learn.agent import RLAgent, load_player
from learn.train import train
from ninepool_ti import ConfigError
from ninepool_ti.game import play_run

SMOKE = Path(__file__).resolve().parents[2] / "configs" / "smoke.yaml"


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory):
    d = tmp_path_factory.mktemp("w")
    cfg = C.load(str(SMOKE))
    cfg.train.iterations = 2
    train(cfg, str(d), progress=False, final_eval=False)
    return d / "ckpt.pt"


def test_exported_weights_hold_the_checkpoints_net_and_play_the_same_games(ckpt, tmp_path):
    out = tmp_path / "w.pt"
    ev = tmp_path / "ev.json"
    ev.write_text(json.dumps({"games": 2, "agents": [{"agent": "rl", "run_out": [True, False]}]}))
    assert weights.main([str(ckpt), str(out), "--eval", str(ev), "--commit", "abc"]) == 0
    assert os.stat(out).st_mode & 0o044 == 0o044  # readable by others
    prov = json.loads((tmp_path / "w.json").read_text())
    assert prov["commit"] == "abc" and prov["adam_steps"] > 0
    assert prov["evaluation"]["agents"][0]["run_out"] == [True, False]  # pairable: --merge
    # Recording an evaluation again leaves the weights file byte for byte the same.
    before = out.read_bytes()
    assert weights.main([str(ckpt), str(out), "--commit", "abc"]) == 0
    assert out.read_bytes() == before
    net_a, cfg_a = load_player(str(ckpt))
    net_b, cfg_b = load_player(str(out))
    assert cfg_a.to_dict() == cfg_b.to_dict()
    for (ka, va), (kb, vb) in zip(net_a.state_dict().items(), net_b.state_dict().items()):
        assert ka == kb and torch.equal(va, vb)
    # The same player: the same games, shot for shot, under noise.
    a = RLAgent(checkpoint=str(ckpt), noise="fastfiz")
    b = RLAgent(checkpoint=str(out), noise="fastfiz")
    assert a.config.robust > 0  # plans for the noise
    for g in range(2):
        ra = play_run(a, g, 11, "fastfiz", keep=True)
        rb = play_run(b, g, 11, "fastfiz", keep=True)
        assert ra.shots == rb.shots
        for x, y in zip(ra.records, rb.records):
            np.testing.assert_array_equal(x.action, y.action)


def test_a_damaged_or_foreign_weights_file_is_refused_in_one_line(ckpt, tmp_path):
    out = tmp_path / "w.pt"
    weights.export(str(ckpt), str(out), {})
    payload = torch.load(out, weights_only=True)
    name = next(iter(payload["net"]))
    payload["net"][name].view(-1)[0] += 1.0  # one changed parameter
    torch.save(payload, tmp_path / "bad.pt")
    with pytest.raises(ConfigError, match="damaged"):
        load_player(str(tmp_path / "bad.pt"))
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(ConfigError):
        weights.read(str(tmp_path / "junk.pt"))
    assert weights.main([str(tmp_path / "missing.pt"), str(tmp_path / "x.pt")]) == 2
    assert not (tmp_path / "x.pt").exists()


# Plays games of a spec in a fresh process whose oneDNN is held to AVX2: rl's float32
# convolutions round differently with AVX-512, and a game's search follows the rounding (the
# evaluation record was made on AVX2 machines; docs/learning.md, "Replaying the record").
_REPLAY = """
import json, sys
from ninepool_ti.agents import make_agent
from ninepool_ti.game import play_run
spec, seed, noise, games = json.loads(sys.argv[1])
agent = make_agent(spec, noise=noise)
runs = [play_run(agent, g, seed, noise) for g in games]
print(json.dumps([[bool(r.run_out), int(r.pocketed)] for r in runs]))
"""


def _replay(spec, ev, games):
    if platform.machine().lower() not in ("x86_64", "amd64"):
        pytest.skip("the evaluation record replays on x86-64 CPUs (oneDNN held to AVX2)")
    env = {**os.environ, "ONEDNN_MAX_CPU_ISA": "AVX2", "NINEPOOL_ARCH": "cpu"}  # as recorded
    arg = json.dumps([spec, ev["seed"], ev["noise"], list(games)])
    out = subprocess.run(
        [sys.executable, "-c", _REPLAY, arg], env=env, capture_output=True, text=True, timeout=900
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return [tuple(x) for x in json.loads(out.stdout.strip().splitlines()[-1])]


def _outcome(row, g):
    return (row["run_out"][g], row["pocketed"][g])


def _differing(a, b):
    """The games two rows of the record played otherwise (run-out or balls pocketed)."""
    return [g for g in range(len(a["run_out"])) if _outcome(a, g) != _outcome(b, g)]


def test_rl_without_a_checkpoint_plays_the_shipped_weights():
    assert os.path.getsize(weights.DEFAULT) < 8e6  # a few MB
    payload = weights.read(weights.DEFAULT)
    prov = payload["provenance"]
    for key in ("commit", "adam_steps", "counters", "sha256"):
        assert key in prov, key
    assert prov["counters"]["games"] > 0 and prov["counters"]["tuples"] > 0
    if prov.get("q_head") == "prior":  # derived: the record says where from, the head is zero
        assert prov["derived_from"]["sha256"] != prov["sha256"]
        assert all(not v.any() for k, v in payload["net"].items() if k.startswith("q_head."))
    # The JSON beside it: the same record plus the paired evaluation of these parameters.
    side = json.loads(Path(weights.DEFAULT).with_suffix(".json").read_text())
    assert side["sha256"] == prov["sha256"] and side["evaluation"]["games"] >= 500
    rows = {row["agent"]: row for row in side["evaluation"]["agents"]}
    assert {"rl (shipped)", "rl (shipped), no value", "mcts"} <= set(rows)
    agent = RLAgent(noise="fastfiz")
    assert agent.config.robust > 0 and agent.value is not None  # the shipped run-out value
    r = play_run(agent, 0, 3, "fastfiz")
    assert r.shots >= 1
    # The record is of the default player: it replays its first games of the evaluation, the
    # first two that the same player without halving played otherwise and the first that it
    # played otherwise with the straight-in placement (a game that began with ball in hand).
    ev, want = side["evaluation"], rows["rl (shipped)"]
    games = [0, 1, *_differing(want, rows["rl (shipped), no halving"])[:2]]
    games += _differing(want, rows["rl (shipped), straight-in placement"])[:1]
    assert _replay("rl", ev, games) == [_outcome(want, g) for g in games]


def test_the_untrained_baseline_is_the_shipped_net_freshly_initialised_and_replays_its_row(
    tmp_path,
):
    # python -m learn.weights SHIPPED OUT --untrained 0: the row "rl (untrained)" of the
    # evaluation record (docs/learning.md: trained against untrained, both with the value),
    # and with --q-head prior the row of nothing learned.
    from ninepool_ti.agents import make_agent

    out = tmp_path / "untrained.pt"
    assert weights.main([weights.DEFAULT, str(out), "--untrained", "0"]) == 0
    shipped, fresh = weights.read(weights.DEFAULT), weights.read(str(out))
    assert fresh["net_config"] == shipped["net_config"]
    assert fresh["provenance"]["untrained_seed"] == 0 and fresh["provenance"]["adam_steps"] == 0
    assert not any(fresh["provenance"]["counters"].values())
    differ = [k for k in shipped["net"] if not torch.equal(shipped["net"][k], fresh["net"][k])]
    assert len(differ) > len(shipped["net"]) // 2  # a new initialisation, not a copy
    side = json.loads(Path(weights.DEFAULT).with_suffix(".json").read_text())
    ev = side["evaluation"]
    rows = {row["agent"]: row for row in ev["agents"]}
    want = rows["rl (untrained)"]
    agent = make_agent(f"rl:checkpoint={out}", noise=ev["noise"])
    assert agent.value is not None  # loaded from a file under noise: the run-out value
    games = [0, 1, *_differing(want, rows["rl (shipped)"])[:1]]
    assert _replay(f"rl:checkpoint={out}", ev, games) == [_outcome(want, g) for g in games]
    # Nothing learned: the same fresh net with its Q head at zero (Q the heuristic prior) and
    # no run-out value, the record's row that shows what the learned parts add.
    bare = tmp_path / "bare.pt"
    assert weights.main([weights.DEFAULT, str(bare), "--untrained", "0", "--q-head", "prior"]) == 0
    want = rows["rl (nothing learned: untrained net, prior Q, no value)"]
    assert want["spec"] == "rl:checkpoint=UNTRAINED_PRIOR.pt,value=none"
    games = [0, *_differing(want, rows["rl (shipped)"])[:1], *_differing(want, rows["mcts"])[:1]]
    spec = f"rl:checkpoint={bare},value=none"
    assert _replay(spec, ev, games) == [_outcome(want, g) for g in games]
    with pytest.raises(SystemExit):
        weights.main([weights.DEFAULT, str(out), "--untrained", "x"])
    assert weights.main([weights.DEFAULT, str(tmp_path / "n.pt"), "--untrained", "-1"]) == 2
    assert not (tmp_path / "n.pt").exists()


def test_rl_with_the_mcts_budget_searches_as_mcts_does():
    # rl:budget=mcts and mcts differ only in their evaluator: the same search settings,
    # Omega(s) size and sweeps, with noise and without.
    from ninepool_ti.agents import make_agent

    for noise in ("fastfiz", None):
        rl = make_agent("rl:budget=mcts", noise=noise)
        mcts = make_agent("mcts", noise=noise)
        assert rl.config == mcts.config
        assert (rl.max_macros, rl.sweep) == (mcts.max_macros, mcts.sweep)
    rl = make_agent("rl:budget=mcts,max_trials=500,max_macros=5", noise="fastfiz")
    assert rl.config.max_trials == 500 and rl.max_macros == 5
    # A player loaded from a file searches with mcts's budget unless told otherwise.
    assert make_agent("rl", noise="fastfiz").config == make_agent("mcts", noise="fastfiz").config
    own = make_agent("rl:budget=checkpoint", noise="fastfiz")
    assert own.config.max_trials == 160 and own.max_macros == 6  # configs/cpu.yaml's
    assert make_agent("rl:budget=checkpoint,max_trials=-1").config.max_trials is None
    for bad, msg in (("budget=fast", "'budget' must be"), ("max_trials=-2", ">= -1")):
        with pytest.raises(ConfigError, match=msg):
            make_agent(f"rl:{bad}")


def test_q_head_prior_derives_a_file_whose_q_is_the_prior_and_whose_pi_is_kept(ckpt, tmp_path):
    # From a weights file with a residual Q (the shipped one's net with a Q head that does
    # something): the Q head is zeroed, so Q(s, A) is exactly the heuristic prior for any
    # trunk features; every other parameter is kept.
    payload = weights.read(weights.DEFAULT)
    gen = torch.Generator().manual_seed(0)
    for name in ("q_head.weight", "q_head.bias"):
        v = payload["net"][name]
        payload["net"][name] = torch.randn(v.shape, generator=gen)
    payload["provenance"] = dict(payload["provenance"], sha256=weights._digest(payload["net"]))
    source = tmp_path / "src.pt"
    torch.save(payload, source)
    out = tmp_path / "pi.pt"
    assert weights.main([str(source), str(out), "--q-head", "prior", "--commit", "x"]) == 0
    src, dst = weights.read(str(source)), weights.read(str(out))
    for name, v in src["net"].items():
        if name.startswith("q_head."):
            assert not dst["net"][name].any(), name
        else:
            assert torch.equal(v, dst["net"][name]), name
    prov = json.loads((tmp_path / "pi.json").read_text())
    assert prov["q_head"] == "prior" and prov["sha256"] != src["provenance"]["sha256"]
    assert prov["derived_from"]["sha256"] == src["provenance"]["sha256"]
    assert prov["counters"] == src["provenance"]["counters"]  # the run it came from
    net, _ = load_player(str(out))
    h = torch.randn(50, net.cfg.dense)
    prior = torch.linspace(-0.99, 0.99, 50)
    with torch.no_grad():
        assert torch.allclose(net.q_from(h, prior), prior)
        net_src, _ = load_player(str(source))
        assert not torch.allclose(net_src.q_from(h, prior), prior)  # the head did something
        assert torch.equal(
            net.pi_from(h, torch.zeros(50, 5)), net_src.pi_from(h, torch.zeros(50, 5))
        )
    # A net without a residual Q has no prior to fall back to: refused, nothing written.
    bad = tmp_path / "bad.pt"
    assert weights.main([str(ckpt), str(bad), "--q-head", "prior"]) == 2
    assert not bad.exists() and not (tmp_path / "bad.json").exists()
