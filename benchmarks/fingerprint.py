"""A behaviour fingerprint: SHA-256 digests of what a refactor must not change.

Hashes, to the bit: ``simulate_shots`` on the 20 reference shots (with traces) and on 8,192
random shots; the mcts player's decisions on 12 bench positions, noise-free and under fastfiz;
the greedy player's; a smoke training run's weights; and the JSON the CLI writes for
``simulate --rules nine-ball`` and ``eval``. Run it before and after a change and compare:

    python benchmarks/fingerprint.py [--json out.json] [--skip-train]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def _results_digest(res) -> str:
    fields = sorted(k for k, v in vars(res).items() if isinstance(v, np.ndarray))
    arrays = [getattr(res, k) for k in fields]
    if getattr(res, "trace", None) is not None:
        t = res.trace
        arrays += [getattr(t, k) for k in sorted(vars(t)) if isinstance(getattr(t, k), np.ndarray)]
    return _digest(*arrays)


def _import(*names):
    """The first of ``module:attr`` names that imports (old and new layouts alike)."""
    import importlib

    for n in names:
        mod, _, attr = n.partition(":")
        try:
            return getattr(importlib.import_module(mod), attr)
        except (ImportError, AttributeError):
            continue
    raise ImportError(names)


def physics() -> dict:
    from ninepool_ti import simulate_shots
    from ninepool_ti.io import parse_shots

    random_layouts = _import(
        "ninepool_ti.game.racks:random_layouts", "ninepool_ti.layouts:random_layouts"
    )
    random_actions = _import(
        "ninepool_ti.game.racks:random_actions", "ninepool_ti.layouts:random_actions"
    )
    shots = json.loads((ROOT / "tests/data/pooltool_reference_shots.json").read_text())["shots"]
    doc = [{"id": s["id"], "balls": s["initial_positions"], "action": s["action"]} for s in shots]
    batch = parse_shots({"shots": doc})
    balls, on, act = batch.balls, batch.on_table, batch.actions
    out = {"reference_20": _results_digest(simulate_shots(balls, on, act, trace=True))}
    rng = np.random.default_rng(0)
    b = random_layouts(8192, rng)
    a = random_actions(8192, rng)
    out["random_8192"] = _results_digest(simulate_shots(b, np.ones((8192, 10), bool), a))
    out["random_512_fastfiz"] = _results_digest(
        simulate_shots(b[:512], np.ones((512, 10), bool), a[:512], noise="fastfiz", seed=3)
    )
    return out


def decisions() -> dict:
    from ninepool_ti import make_table
    from ninepool_ti.agents import make_agent

    random_break = _import(
        "ninepool_ti.game.runout:random_break", "ninepool_ti.evaluate:random_break"
    )
    table = make_table("9ft")
    states, g = [], 0
    while len(states) < 12:
        s, _ = random_break(np.random.default_rng([5, g]), table)
        g += 1
        if s.on_table[0] and s.ball_on > 0:
            states.append(s)
    out = {}
    for spec, noise in (
        ("mcts", None),
        ("mcts", "fastfiz"),
        ("greedy", None),
        ("greedy", "fastfiz"),
    ):
        agent = make_agent(spec, noise=noise)
        acts = []
        for k, s in enumerate(states):
            d = agent.decide(s, table, np.random.default_rng([9, k]))
            acts.append(np.asarray(d.action, np.float64))
        out[f"{spec}_{noise or 'none'}"] = _digest(np.stack(acts))
    return out


def _cli(*args, cwd):
    exe = Path(sys.executable).with_name("ninepool")
    subprocess.run([str(exe), *args], check=True, cwd=cwd, capture_output=True)


def cli(tmp: Path) -> dict:
    played = json.loads((ROOT / "tests/data/pooltool_reference_shots.json").read_text())["shots"]
    doc = {
        "table": "9ft",
        "shots": [
            {"id": s["id"], "balls": s["initial_positions"], "action": s["action"]} for s in played
        ],
    }
    (tmp / "shots.json").write_text(json.dumps(doc))
    _cli(
        "simulate", "--input", "shots.json", "--output", "res.json", "--rules", "nine-ball", cwd=tmp
    )
    doc["noise"], doc["seed"] = "fastfiz", 3
    (tmp / "noisy.json").write_text(json.dumps(doc))
    _cli("simulate", "--input", "noisy.json", "--output", "noisy_res.json", cwd=tmp)
    _cli(
        "eval",
        "--agent",
        "greedy",
        "--games",
        "6",
        "--seed",
        "7",
        "--noise",
        "fastfiz",
        "--json",
        "ev.json",
        cwd=tmp,
    )
    ev = json.loads((tmp / "ev.json").read_text())
    ev.pop("mean_decision_s", None)
    return {
        "simulate_json": hashlib.sha256((tmp / "res.json").read_bytes()).hexdigest()[:16],
        "simulate_noisy_json": hashlib.sha256((tmp / "noisy_res.json").read_bytes()).hexdigest()[
            :16
        ],
        "eval_json": hashlib.sha256(json.dumps(ev, sort_keys=True).encode()).hexdigest()[:16],
    }


def train(tmp: Path) -> dict:
    from learn.learner import read_checkpoint  # torch: only for this part (--skip-train)

    _cli(
        "train",
        "--config",
        str(ROOT / "configs/smoke.yaml"),
        "--run-dir",
        "run",
        "--fresh",
        cwd=tmp,
    )
    ck = read_checkpoint(tmp / "run" / "ckpt.pt")  # the checked file format (header + torch bytes)
    out = {}
    for key in ("net", "target"):
        sd = ck["learner"].get(key)
        if sd:
            out[f"weights_{key}"] = _digest(*[sd[k].numpy() for k in sorted(sd)])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--json")
    ap.add_argument("--skip-train", action="store_true")
    args = ap.parse_args()
    os.environ.setdefault("NINEPOOL_THREADS", "2")
    out = {}
    out.update(physics())
    out.update(decisions())
    with tempfile.TemporaryDirectory() as d:
        out.update(cli(Path(d)))
        if not args.skip_train:
            out.update(train(Path(d)))
    for k, v in out.items():
        print(f"{k:24s} {v}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
