"""``train.init_from`` starts a run from given weights (fine-tuning): the nets hold exactly
those parameters before the first update, the file's SHA-256 is recorded and survives a
resume, and a missing file or a network of another shape is one line before any work."""

import hashlib
import json
from pathlib import Path

import pytest
import torch

from learn import config as C
from learn import weights
from learn.agent import load_player
from learn.learner import read_checkpoint
from learn.nets import Q_PARAMS
from learn.run import Run
from learn.train import train
from ninepool_ti import ConfigError

ROOT = Path(__file__).resolve().parents[2]
SMOKE = ROOT / "configs" / "smoke.yaml"
SMALL = ["selfplay.games_per_iteration=2", "selfplay.max_shots=4", "train.updates_per_iteration=4"]


def _cfg(*extra, iterations=1):
    cfg = C.load(str(SMOKE), [*SMALL, *extra])
    cfg.train.iterations = iterations
    return cfg


def _params(net):
    return {k: v.detach().clone() for k, v in net.state_dict().items()}


def _same(a, b):
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """A trained smoke run's checkpoint, seed 5 (so its init differs from seed 0's)."""
    d = tmp_path_factory.mktemp("src") / "run"
    train(_cfg("train.seed=5"), str(d), progress=False, final_eval=False)
    return d / "ckpt.pt"


def test_a_run_starts_from_the_given_checkpoint_and_records_its_digest(source, tmp_path):
    want = _params(load_player(str(source))[0])
    fresh = Run(_cfg(), str(tmp_path / "fresh"))
    assert not _same(_params(fresh.net), want)  # a random init is something else
    run = Run(_cfg(f"train.init_from={source}"), str(tmp_path / "ft"))
    assert _same(_params(run.net), want)
    assert _same(_params(run.learner.net), want)
    digest = hashlib.sha256(source.read_bytes()).hexdigest()
    assert run.init == {"path": str(source.resolve()), "sha256": digest}


def test_the_digest_reaches_the_checkpoint_and_the_summary_and_survives_a_resume(source, tmp_path):
    d = tmp_path / "ft"
    cfg = _cfg(f"train.init_from={source}")
    train(cfg, str(d), progress=False, final_eval=False)
    digest = hashlib.sha256(source.read_bytes()).hexdigest()
    assert read_checkpoint(str(d / "ckpt.pt"))["extra"]["init"]["sha256"] == digest
    assert json.loads((d / "summary.json").read_text())["init_from"]["sha256"] == digest
    trained = _params(load_player(str(d / "ckpt.pt"))[0])
    resumed = Run(_cfg(f"train.init_from={source}", iterations=2), str(d), resume=True)
    assert _same(_params(resumed.net), trained)  # the run's own weights, not the init again
    assert resumed.init["sha256"] == digest


def test_shipped_names_the_weights_that_ship_with_the_package(tmp_path):
    cfg = C.load(C.find("cpu"), ["train.init_from=shipped"])
    run = Run(cfg, str(tmp_path / "ft"))
    payload = weights.read(weights.DEFAULT)
    assert _same(_params(run.net), {k: v for k, v in payload["net"].items()})
    assert run.init["path"] == weights.DEFAULT


def test_a_q_head_of_another_form_is_not_loaded(source, tmp_path):
    """The smoke run's Q is plain tanh; a config with the logit residual Q keeps the trunk
    and pi of the file and its own fresh Q head, and records why."""
    want = _params(load_player(str(source))[0])
    cfg = _cfg(f"train.init_from={source}", "net.q_residual=true", "net.q_residual_form=logit")
    fresh = _params(
        Run(_cfg("net.q_residual=true", "net.q_residual_form=logit"), str(tmp_path / "f")).net
    )
    run = Run(cfg, str(tmp_path / "ft"))
    got = _params(run.net)
    assert all(torch.equal(got[k], want[k]) for k in got if not k.startswith(Q_PARAMS))
    assert all(torch.equal(got[k], fresh[k]) for k in got if k.startswith(Q_PARAMS))
    assert "q_prior_scale" in got and "q_prior_scale" not in want
    assert not torch.equal(got["q_head.weight"], want["q_head.weight"])
    assert run.init["q_head"] == "not loaded: the file's Q is 'plain', this config's 'logit'"


@pytest.mark.parametrize(
    "value, message",
    [
        ("shipped", "holds a network of another shape than this config's net"),
        ("missing.pt", "no such checkpoint: missing.pt"),
    ],
)
def test_a_wrong_init_is_one_line_before_any_folder(tmp_path, monkeypatch, value, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match=message):
        Run(_cfg(f"train.init_from={value}"), str(tmp_path / "r"))
    assert not (tmp_path / "r").exists()
