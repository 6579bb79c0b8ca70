"""Self-play scale-out: games/hour with 1 and 2 workers on the local backend (spawned
processes) and on Ray (actors on a local Ray instance, same machine), and Ray's overhead.

Every configuration plays the same games (configs/cpu.yaml, an untrained net seeded 0, game ids
from --games), so the figures compare engines, not luck; the script checks that the games
played are identical. Worker start-up (ti.init, kernel compile, net build) is excluded: each
configuration first plays --warmup games.

    python benchmarks/bench_scale.py [--games 16] [--warmup 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import os
import time

import torch
from bench_common import write_json


def _signature(logs):
    return [(lg.game_id, lg.pocketed, [t.micro.tobytes() for t in lg.transitions]) for lg in logs]


def main():
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--games", type=int, default=48, help="games timed per configuration")
    ap.add_argument("--warmup", type=int, default=2, help="untimed games per configuration")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--config", default=None, help="training config (default configs/cpu.yaml)")
    ap.add_argument("--json")
    args = ap.parse_args()

    from learn import config as C
    from learn import ray_backend
    from learn.nets import build_net
    from learn.selfplay import SelfPlay

    here = os.path.dirname(os.path.abspath(__file__))
    cfg = C.load(args.config or os.path.join(here, "..", "configs", "cpu.yaml"))
    torch.manual_seed(0)
    net = build_net(cfg.net)
    warm = list(range(10_000, 10_000 + args.warmup))
    ids = list(range(args.games))
    seed = 0
    ray_backend.connect(num_cpus=os.cpu_count())
    rows, sigs = [], {}
    for backend in ("local", "ray"):
        for w in args.workers:
            cfg.selfplay.workers = w
            if backend == "local":
                sp = SelfPlay(cfg, net)
            else:
                sp = ray_backend.RaySelfPlay(cfg, net, workers=w)
            try:
                sp.play(warm, seed)
                t0 = time.perf_counter()
                logs = sp.play(ids, seed)
                dt = time.perf_counter() - t0
            finally:
                sp.close()
            sigs[(backend, w)] = _signature(logs)
            shots = sum(len(lg.shots) for lg in logs)
            rows.append(
                dict(
                    backend=backend,
                    workers=w,
                    games=len(logs),
                    shots=shots,
                    wall_s=dt,
                    games_per_hour=len(logs) / dt * 3600,
                    shots_per_s=shots / dt,
                )
            )
    ref = sigs[("local", args.workers[0])]
    identical = all(s == ref for s in sigs.values())
    by = {(r["backend"], r["workers"]): r for r in rows}
    for r in rows:
        loc = by[("local", r["workers"])]
        r["vs_local_same_workers"] = r["games_per_hour"] / loc["games_per_hour"]
        r["vs_same_backend_1_worker"] = (
            r["games_per_hour"] / by[(r["backend"], args.workers[0])]["games_per_hour"]
        )
    print(
        f"{'backend':8} {'workers':>7} {'games':>5} {'wall s':>7} {'games/h':>9} "
        f"{'vs local':>8} {'vs 1 worker':>11}"
    )
    for r in rows:
        print(
            f"{r['backend']:8} {r['workers']:>7} {r['games']:>5} {r['wall_s']:>7.1f} "
            f"{r['games_per_hour']:>9,.0f} {r['vs_local_same_workers']:>8.2f} "
            f"{r['vs_same_backend_1_worker']:>11.2f}"
        )
    print(f"same games on every backend and worker count: {'yes' if identical else 'NO'}")
    out = {
        "config": cfg.name,
        "cpus": os.cpu_count(),
        "rows": rows,
        "identical_games": identical,
    }
    write_json(args.json, out)
    return 0 if identical else 1


if __name__ == "__main__":
    raise SystemExit(main())
