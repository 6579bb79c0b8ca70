"""Games side by side: games/hour of the run-out protocol with B games in flight, their
searches' calls merged (``ninepool_ti.game.play_runs``), against one game after another, on
the same games; checks that every B gives the same outcomes.

    python benchmarks/bench_side_by_side.py [--agents mcts rl] [--games 48] [--sizes 1 4 16]

Each agent plays games 0..N-1 of one seed under fastfiz noise at every B, in one process
(the kernels compiled and the net loaded before the clock starts). B = 1 is ``play_run`` one
game after another.
"""

from __future__ import annotations

import argparse
import time

from bench_common import write_json


def main():
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--agents", nargs="+", default=["mcts", "rl"])
    ap.add_argument("--games", type=int, default=48)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 4, 16])
    ap.add_argument("--seed", type=int, default=2031)
    ap.add_argument("--noise", default="fastfiz")
    ap.add_argument("--json")
    args = ap.parse_args()
    if args.games < 1 or min(args.sizes) < 1:
        raise SystemExit("--games and every --sizes must be at least 1")

    import torch

    from ninepool_ti import make_agent, make_table
    from ninepool_ti.game import play_run, play_runs

    table = make_table("9ft")
    out = {"games": args.games, "seed": args.seed, "noise": args.noise, "agents": {}}
    for spec in args.agents:
        agent = make_agent(spec, noise=args.noise)
        with torch.no_grad():
            play_run(agent, args.games + 1, args.seed, args.noise, table)  # compile, load
            rows, reference = {}, None
            for b in args.sizes:
                t = time.perf_counter()
                games = range(args.games)
                if b == 1:
                    res = [play_run(agent, g, args.seed, args.noise, table) for g in games]
                else:
                    res = play_runs(agent, games, args.seed, args.noise, table, b)
                wall = time.perf_counter() - t
                outcome = [(r.run_out, r.pocketed, r.shots) for r in res]
                reference = reference or outcome
                decisions = sum(r.shots for r in res)
                rows[b] = {
                    "wall_s": wall,
                    "games_per_hour": args.games / wall * 3600,
                    "decisions_per_s": decisions / wall,
                    "same_games_as_first": outcome == reference,
                    "run_outs": sum(r.run_out for r in res),
                }
        base = rows[args.sizes[0]]["games_per_hour"]
        for b, row in rows.items():
            row["speedup"] = row["games_per_hour"] / base
            print(
                f"{spec:6} B={b:<3} {row['games_per_hour']:>8,.0f} games/h "
                f"{row['decisions_per_s']:>6.1f} decisions/s  {row['speedup']:.2f}x  "
                f"same games: {row['same_games_as_first']}"
            )
        out["agents"][spec] = rows
    write_json(args.json, out)


if __name__ == "__main__":
    main()
