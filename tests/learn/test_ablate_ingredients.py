"""benchmarks/ablate_ingredients.py: one corpus of tagged tuples, recipes trained on its subsets."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import ablate_ingredients as ab  # noqa: E402

from learn import weights  # noqa: E402
from learn.agent import load_player  # noqa: E402
from learn.selfplay import SOURCES  # noqa: E402


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    out = tmp_path_factory.mktemp("abl") / "corpus.npz"
    meta = ab.collect(3, 11, str(out), side_by_side=3, progress=False)
    return out, meta


def test_collect_tags_every_tuple_and_counts_them(corpus):
    out, meta = corpus
    data, saved = ab.load_corpus(str(out))
    assert saved == meta and meta["games"] == 3
    src = data["source"]
    assert len(src) == len(data["reward"]) and set(np.unique(src)) <= set(range(len(SOURCES)))
    assert {s: int((src == i).sum()) for i, s in enumerate(SOURCES)} == meta["tuples"]
    assert meta["tuples"]["played"] == meta["shots"] > 0  # one played tuple per shot
    assert meta["tuples"]["replay"] > meta["tuples"]["played"]
    val = src == SOURCES.index("value")
    assert val.any() and data["terminal"][val].all()
    assert np.array_equal(data["next_balls"][val], data["balls"][val])
    assert set(np.unique(data["game_id"])) == {0, 1, 2}


def test_recipes_are_nested_subsets_of_the_corpus(corpus):
    data, meta = ab.load_corpus(str(corpus[0]))
    sizes = {r: len(ab.recipe_rows(data["source"], r)) for r in ab.RECIPES}
    t = meta["tuples"]
    assert sizes["played"] == t["played"]
    assert sizes["replay"] == t["played"] + t["replay"]
    assert sizes["value"] == sum(t.values())


def test_train_changes_the_untrained_net_and_writes_a_player_with_its_provenance(corpus, tmp_path):
    out = tmp_path / "played.pt"
    prov = ab.train(str(corpus[0]), "played", str(out), steps=3, progress=False)
    init = tmp_path / "u.pt"
    ab.untrained(str(init))
    net0, _ = load_player(str(init))
    net1, cfg = load_player(str(out))
    changed = [k for k, v in net1.state_dict().items() if not torch.equal(v, net0.state_dict()[k])]
    assert changed  # three Adam steps moved the weights
    assert cfg.learner.bootstrap == "value"
    saved = weights.read(str(out))["provenance"]
    assert saved["recipe"] == prov["recipe"] == "played" and saved["adam_steps"] == 3
    assert saved["counters"]["tuples"] == corpus[1]["tuples"]["played"]
    assert saved["corpus"]["sha256"] == ab._sha256(str(corpus[0]))
    json.dumps(prov)  # a JSON record


def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a corpus")
    out = tmp_path / "x.pt"
    with pytest.raises(SystemExit) as e:
        ab.main(["train", str(bad), "--recipe", "replay", "--out", str(out), "--quiet"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ablate_ingredients: error:") and "\n" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]
    with pytest.raises(SystemExit):
        ab.main(["train", str(tmp_path / "none.npz"), "--recipe", "replay", "--out", str(out)])
    assert "no such file" in capsys.readouterr().err
    for argv, says in (
        (["collect", "--seed", "-3", "--out", str(tmp_path / "c.npz")], "--seed"),
        (["collect", "--games", "0", "--out", str(tmp_path / "c.npz")], "--games"),
        (["collect", "--out", str(tmp_path / "c.txt")], ".npz"),
        (["train", str(bad), "--recipe", "played", "--out", str(tmp_path / "w.json")], ".pt"),
    ):
        with pytest.raises(SystemExit) as e:
            ab.main(argv + ["--quiet"])
        err = capsys.readouterr().err.strip()
        assert e.value.code == 2 and says in err and "\n" not in err, argv
    assert list(tmp_path.iterdir()) == [bad]
    half = tmp_path / "half.npz"  # an .npz with a meta record but not the replay's fields
    np.savez(half, meta=np.array(json.dumps({"games": 1, "run_outs": 0})))
    with pytest.raises(SystemExit):
        ab.main(["train", str(half), "--recipe", "played", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert "lacks" in err and "source" in err and "\n" not in err and not out.exists()
