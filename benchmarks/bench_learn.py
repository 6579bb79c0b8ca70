"""Learner throughput: inference images/s by batch size, the search evaluator's (state, macro)
pairs/s, Adam steps/s at batch 32, and self-play games/hour, tuples/hour and Adam steps/s side
by side (configs/cpu.yaml under its fastfiz noise, updates included): cpu.yaml as it is (the
run-out value, selfplay.value runout and learner.bootstrap value, so that neither the search's
next states nor the learner's targets pass through the net; the Adam steps in a learner process
beside self-play, train.async_updates), the same with the steps in turns, and cpu.yaml as it
was before session 14 (the learned Q on next states, steps in turns) with its 8 games side by
side, one by one and with the Q fixed at the prior (net.q_residual_scale 0), for the small
(configs/cpu.yaml) and the paper's network, on this machine.

    python benchmarks/bench_learn.py [--json out.json] [--selfplay-s 30]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

import numpy as np
import torch
from bench_common import write_json

#: (JSON key, what it is, ``--set`` overrides) of the self-play runs: cpu.yaml as it is (the
#: run-out value valuing next states in the search and in the learner's targets, its Adam steps
#: in a learner process beside self-play, its games 8 side by side); the same with the steps in
#: turns with self-play (the paper's loop); and cpu.yaml as it was before session 14 (the
#: learned Q valuing next states, steps in turns), with its games side by side and one by one,
#: and with the Q fixed at the prior.
_BEFORE = ["train.async_updates=false", "selfplay.value=none", "learner.bootstrap=net"]
SELFPLAY_RUNS = (
    ("selfplay_cpu", "cpu.yaml: the run-out value, updates beside self-play", []),
    ("selfplay_cpu_in_turns", "cpu.yaml, updates in turns", ["train.async_updates=false"]),
    ("selfplay_learned_q", "the learned Q on next states, updates in turns", _BEFORE),
    (
        "selfplay_learned_q_one_by_one",
        "the learned Q, one by one, updates in turns",
        [*_BEFORE, "selfplay.side_by_side=1"],
    ),
    ("selfplay_prior_q", "Q = prior, updates in turns", [*_BEFORE, "net.q_residual_scale=0.0"]),
)


def _time(f, min_s=1.0):
    f()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < min_s or n < 2:
        f()
        n += 1
    return (time.perf_counter() - t0) / n


def main():
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--json")
    ap.add_argument("--selfplay-s", type=float, default=30.0)
    args = ap.parse_args()

    from learn import config as C
    from learn.learner import Learner
    from learn.net_evaluator import NetEvaluator
    from learn.nets import build_net
    from learn.replay_buffer import Batch
    from learn.train import train
    from ninepool_ti import make_table
    from ninepool_ti.game import GameState, macros_batch, random_layouts
    from ninepool_ti.game.features import features

    table = make_table("9ft")
    rng = np.random.default_rng(0)
    here = os.path.dirname(os.path.abspath(__file__))
    cpu_yaml = os.path.join(here, "..", "configs", "cpu.yaml")
    cfgs = {
        "cpu": C.load(cpu_yaml),
        "paper": C.load(os.path.join(here, "..", "configs", "paper.yaml")),
    }
    out = {"threads": torch.get_num_threads(), "nets": {}}
    balls = random_layouts(64, rng)
    on = np.ones((64, 10), bool)
    om = macros_batch(balls, on, table, max_per_state=8)
    x, _ = features(balls, on, om, table)
    for name, cfg in cfgs.items():
        net = build_net(cfg.net).eval()
        row = {"parameters": net.count_parameters(), "inference_images_per_s": {}}
        for b in (1, 32, 256):
            xb = torch.from_numpy(
                np.ascontiguousarray(x[:b] if b <= len(x) else np.resize(x, (b, *x.shape[1:])))
            )
            dm = torch.zeros(b, 5)
            dm[:, 1] = 2.0
            qp = torch.zeros(b)  # the prior of a q_residual net
            with torch.no_grad():
                dt = _time(lambda net=net, xb=xb, dm=dm, qp=qp: net(xb, dm, qp), 0.5)
            row["inference_images_per_s"][b] = b / dt
        # Adam steps at batch 32 (features of s and of every A' of s' included).
        learner = Learner(build_net(cfg.net), cfg.learner, table)
        n = 32
        idx = rng.integers(0, len(balls), n)
        from learn.replay_buffer import Transition, stack_transitions

        ts = [
            Transition(
                balls[i].astype(np.float32),
                on[i],
                om[i][0],
                np.zeros(5, np.float32),
                0.0,
                balls[(i + 1) % 64].astype(np.float32),
                on[i],
                False,
            )
            for i in idx
        ]
        batch = Batch(stack_transitions(ts))
        row["adam_steps_per_s"] = 1.0 / _time(lambda lr=learner, bt=batch: lr.step(bt), 2.0)
        # What the search asks: Q and pi of 6 macros for each of 64 states in one call.
        ev = NetEvaluator(build_net(cfg.net), table)
        states = [GameState(balls[i], on[i]) for i in range(64)]
        six = [o[:6] for o in om]
        dt = _time(lambda ev=ev, st=states, ms=six: ev.q(st, ms), 1.0)
        row["evaluator_pairs_per_s"] = sum(map(len, six)) / dt
        out["nets"][name] = row
    # Self-play games/hour on this machine with configs/cpu.yaml (updates included), as it is
    # and as SELFPLAY_RUNS changes it; after an untimed iteration, so that the first row does
    # not pay for loading the compiled kernels.
    with tempfile.TemporaryDirectory() as d:
        warm = C.load(cpu_yaml, _BEFORE)
        warm.train.iterations = 1
        train(warm, d, progress=False, final_eval=False)
    for key, _, overrides in SELFPLAY_RUNS:
        with tempfile.TemporaryDirectory() as d:
            cfg = C.load(cpu_yaml, overrides)
            cfg.train.time_budget_s = args.selfplay_s
            s = train(cfg, d, progress=False, final_eval=False)
            with open(os.path.join(d, "metrics.jsonl")) as f:
                rows = [json.loads(line) for line in f]
            play_s = sum(r.get("time/selfplay_s", 0.0) for r in rows)
            learn_s = sum(r.get("time/learn_s", 0.0) for r in rows)
        out[key] = {
            "games": s["games"],
            "wall_s": s["wall_s"],
            "tuples": s["tuples"],
            "updates": s["updates"],
            "games_per_hour": s["games"] / s["wall_s"] * 3600,
            "tuples_per_hour": s["tuples"] / s["wall_s"] * 3600,
            "adam_steps_per_s": s["updates"] / s["wall_s"],
            "games_per_day": s["games"] / s["wall_s"] * 86400,
            "selfplay_s": play_s,
            "learn_s": learn_s,
            "selfplay_only_games_per_hour": s["games"] / play_s * 3600 if play_s else 0.0,
        }
    out["paper_games_per_day"] = 80_000  # 16 CPUs + 2 GPUs (§III-C)
    for name, row in out["nets"].items():
        ips = ", ".join(f"B={b}: {v:,.0f}" for b, v in row["inference_images_per_s"].items())
        print(
            f"{name:6} {row['parameters']:>11,} params | inference images/s {ips} | "
            f"evaluator pairs/s: {row['evaluator_pairs_per_s']:,.0f} | "
            f"Adam steps/s at 32: {row['adam_steps_per_s']:.2f}"
        )
    for key, what, _ in SELFPLAY_RUNS:
        sp = out[key]
        print(
            f"self-play ({what}, {out['threads']} threads, updates included): "
            f"{sp['games_per_hour']:,.0f} games/hour, {sp['tuples_per_hour']:,.0f} tuples/hour, "
            f"{sp['adam_steps_per_s']:.2f} Adam steps/s "
            f"(= {sp['games_per_day']:,.0f} games/day; paper: 80,000/day on 16 CPUs + 2 GPUs); "
            f"self-play {sp['selfplay_s']:.0f} s, updates {sp['learn_s']:.0f} s: "
            f"{sp['selfplay_only_games_per_hour']:,.0f} games/hour of self-play alone"
        )
    write_json(args.json, out)


if __name__ == "__main__":
    main()
