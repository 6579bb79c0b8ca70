"""Agreement with pooltool 0.6.0 on the shots our players chose.

tests/data/pooltool_played_shots.json: 1,381 shots of noise-free mcts and greedy run-outs,
re-simulated in pooltool. Random shots agree easily; chosen shots bank, kick and cut thin, so
they test the cushion contact geometry (docs/physics.md).
"""

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from ninepool_ti import BALL_IDS, POCKET_IDS, simulate_shots
from ninepool_ti.io import parse_shots

DATA = json.loads(
    (Path(__file__).resolve().parents[1] / "data" / "pooltool_played_shots.json").read_text()
)
SHOTS = DATA["shots"]
KINDS = ("direct", "bank", "kick", "combo", "safe", "sweep")
MIN_PER_KIND = 20  # kinds with fewer stable shots are reported, not asserted


def arrays(shots=SHOTS):
    """The shots as simulate_shots' balls, on_table and actions arrays (the shot-file reader)."""
    batch = parse_shots({"shots": [{k: s[k] for k in ("id", "balls", "action")} for s in shots]})
    return batch.balls, batch.on_table, batch.actions


def outcome_agrees(res, k, s) -> bool:
    """Same first ball hit and the same set of (ball, pocket) pocketed as pooltool."""
    fh = int(res.first_hit[k])
    ours = (
        BALL_IDS[fh] if fh >= 0 else None,
        sorted((BALL_IDS[b], POCKET_IDS[p]) for b, p, _ in res.pocketed(k)),
    )
    ref = s["pooltool"]
    theirs = (ref["first_ball_hit"], sorted((p["ball"], p["pocket"]) for p in ref["pocketed"]))
    return ours == theirs


def report(res, shots=SHOTS) -> dict:
    """Per macro kind over the stable shots: count, agreement rate, and the cue ball's final
    distance to pooltool's (median, 90th percentile; shots where both leave it on the table)."""
    agree, dist = defaultdict(list), defaultdict(list)
    for k, s in enumerate(shots):
        if not s["outcome_stable"]:
            continue
        kind = s["macro"]["kind"]
        agree[kind].append(outcome_agrees(res, k, s))
        cue = s["pooltool"]["final"].get("cue")
        if cue is not None and res.on_table[k, 0]:
            dist[kind].append(float(np.hypot(*(res.final_xy[k, 0] - cue))))
    out = {}
    for kind in [*KINDS, "all"]:
        a = sum(agree.values(), []) if kind == "all" else agree[kind]
        d = sum(dist.values(), []) if kind == "all" else dist[kind]
        out[kind] = {
            "n": len(a),
            "agree": float(np.mean(a)) if a else float("nan"),
            "cue_d50": float(np.median(d)) if d else float("nan"),
            "cue_d90": float(np.percentile(d, 90)) if d else float("nan"),
        }
    return out


def print_report(rep) -> None:
    print("\nplayed shots, stable: outcome agreement and cue-ball final distance (m) to pooltool")
    for kind, r in rep.items():
        print(
            f"  {kind:7s} n={r['n']:4d} agree={100 * r['agree']:5.1f}%  "
            f"cue median={r['cue_d50']:.4f} p90={r['cue_d90']:.4f}"
        )


@pytest.fixture(scope="module")
def rep():
    res = simulate_shots(*arrays())
    assert not res.truncated.any()
    return report(res)


def test_every_kind_is_present(rep):
    assert sum(rep[k]["n"] for k in KINDS) == rep["all"]["n"] > 900
    assert all(rep[k]["n"] > 0 for k in KINDS)


def test_outcomes_agree_on_stable_played_shots(rep, capsys):
    with capsys.disabled():
        print_report(rep)
    assert rep["all"]["agree"] >= 0.97


@pytest.mark.parametrize("kind", KINDS)
def test_outcomes_agree_per_kind(rep, kind):
    if rep[kind]["n"] < MIN_PER_KIND:
        pytest.skip(f"only {rep[kind]['n']} stable {kind} shots")
    assert rep[kind]["agree"] >= 0.90
