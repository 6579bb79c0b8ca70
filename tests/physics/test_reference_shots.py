"""Agreement with pooltool 0.6.0 on the 20 reference shots of tests/data (same table, same
parameters, same conventions)."""

import json
from pathlib import Path

import numpy as np
import pytest

from ninepool_ti import POCKET_IDS, make_table, simulate_shots
from ninepool_ti.io import parse_shots, shot_summary

DATA_DIR = Path(__file__).resolve().parents[1] / "data"

DATA = json.loads((DATA_DIR / "pooltool_reference_shots.json").read_text())
SHOTS = DATA["shots"]


def _arrays():
    """The shots as arrays, through the shot-file reader."""
    doc = [{"id": s["id"], "balls": s["initial_positions"], "action": s["action"]} for s in SHOTS]
    batch = parse_shots({"shots": doc})
    return batch.balls, batch.on_table, batch.actions


@pytest.fixture(scope="module")
def results():
    return simulate_shots(*_arrays(), trace=True)


def test_the_9ft_table_is_the_reference_table():
    t = make_table("9ft")
    ref = DATA["physics"]["table"]
    for k, pid in enumerate(POCKET_IDS):
        assert t.pockets[k, :2] == pytest.approx(ref["pockets"][pid]["center"], abs=1e-15)
        assert t.pockets[k, 2] == ref["pockets"][pid]["radius"]
    for k, sid in enumerate(t.linear_ids):
        seg = ref["linear_cushions"][sid]
        assert t.linear[k] == pytest.approx(seg["p1"][:2] + seg["p2"][:2], abs=1e-15)
    for k, sid in enumerate(t.jaw_ids):
        assert t.jaws[k] == pytest.approx(
            ref["circular_cushions"][sid]["center"][:2] + [ref["circular_cushions"][sid]["radius"]]
        )


@pytest.mark.parametrize("k", range(len(SHOTS)), ids=[s["id"] for s in SHOTS])
def test_cue_strike_matches_reference(results, k):
    s = SHOTS[k]
    st = results.trace.states[k, 0, 0]
    assert st[2:4] == pytest.approx(s["cue_ball_after_strike"]["v"][:2], abs=1e-9)
    assert st[4:7] == pytest.approx(s["cue_ball_after_strike"]["w"], abs=1e-7)


STABLE = [k for k, s in enumerate(SHOTS) if s["perturbation"]["outcome_stable"]]


@pytest.mark.parametrize("k", STABLE, ids=[SHOTS[k]["id"] for k in STABLE])
def test_outcome_agrees_on_stable_shots(results, k):
    s = SHOTS[k]
    summ = shot_summary(results, k)
    assert summ["first_ball_hit"] == s["first_ball_hit"]
    want = sorted((p["ball"], p["pocket"]) for p in s["pocketed"])
    got = sorted((p["ball"], p["pocket"]) for p in summ["pocketed"])
    assert got == want


def _direct(s):
    # The first ball-ball event comes before any cushion contact.
    for e in s["events"]:
        if e["type"] == "ball_ball":
            return True
        if "cushion" in e["type"]:
            return False
    return False


def test_first_contact_time_agrees_on_direct_hits(results):
    direct = [k for k, s in enumerate(SHOTS) if _direct(s)]
    assert len(direct) >= 12
    for k in direct:
        assert results.first_hit_time[k] == pytest.approx(SHOTS[k]["first_hit_time"], abs=1e-9)


def test_report_final_position_differences(results, capsys):
    # Not an assertion on physics beyond a loose bound: the cushion and friction models differ
    # in detail, so long multi-cushion paths diverge. The figures go to docs/physics.md.
    rows = []
    for k, s in enumerate(SHOTS):
        summ = shot_summary(results, k)
        d = [
            np.hypot(*(np.array(summ["final"][b]) - v["xy"]))
            for b, v in s["final"].items()
            if v["on_table"] and b in summ["final"]
        ]
        rows.append((s["id"], s["category"], max(d) if d else 0.0))
    with capsys.disabled():
        print("\nfinal-position difference to pooltool (max over balls, m):")
        for r in rows:
            print(f"  {r[0]:9s} {r[1]:17s} {r[2]:.4f}")
    simple = [r[2] for r in rows if r[1] in ("straight_pot", "stop_draw_follow")]
    assert max(simple) < 0.01
