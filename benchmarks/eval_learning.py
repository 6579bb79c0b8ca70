"""Does training improve play? The run-out protocol on held-out games for a run's checkpoint,
an untrained network of the same configuration (same search), and the pure-search mcts player.

    python benchmarks/eval_learning.py --run-dir runs/NAME [--games 200] [--json out.json]
        [--set search.max_trials=8 ...]

``--set`` changes the search (or noise) of both nets alike, e.g. a small trial budget, where
the nets' Q and pi decide more of the play.
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np
import torch


def main():
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--run-dir", required=True)
    ap.add_argument("--games", type=int, default=200)
    ap.add_argument("--seed", type=int, default=2_000_003, help="held-out games (not self-play)")
    ap.add_argument("--json")
    ap.add_argument("--skip-mcts", action="store_true")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override the run's config for both nets (search.*, selfplay.noise)",
    )
    args = ap.parse_args()

    from learn.agent import RLAgent, load_player, mcts_like
    from learn.nets import build_net
    from ninepool_ti.game import evaluate
    from ninepool_ti.io import plot_hist

    net, cfg = load_player(os.path.join(args.run_dir, "ckpt.pt"))
    if args.set:
        from learn import config as C

        cfg = C.from_dict(C.apply_overrides(cfg.to_dict(), args.set, "--set"), "--set")
    noise = cfg.selfplay.noise
    torch.manual_seed(cfg.train.seed)
    fresh = build_net(cfg.net).eval()
    players = {
        "rl (trained)": RLAgent.from_config(net, cfg, noise=noise),
        "rl (untrained)": RLAgent.from_config(fresh, cfg, noise=noise),
    }
    if not args.skip_mcts:
        players["mcts"] = mcts_like(cfg)
    rows = []
    for name, agent in players.items():
        r = evaluate(
            agent, games=args.games, seed=args.seed, noise=noise, progress=True, agent_name=name
        )
        r["mean_pocketed"] = float(np.dot(np.arange(10), r["consecutive_hist"]) / args.games)
        rows.append(r)
        lo, hi = r["run_out_ci95"]
        print(
            f"{name:15} run-out {r['run_out_rate']:6.1%} [{lo:.1%}, {hi:.1%}]  "
            f"mean balls in a row {r['mean_pocketed']:.2f}  hist {r['consecutive_hist']}  "
            f"{r['mean_decision_s'] * 1e3:.0f} ms/decision"
        )
    out = {
        "run_dir": args.run_dir,
        "noise": noise,
        "games": args.games,
        "seed": args.seed,
        "overrides": args.set,
        "results": rows,
    }
    path = args.json or os.path.join(args.run_dir, "eval_learning.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
    plot_hist(rows, os.path.splitext(path)[0] + ".png", title=f"held-out games ({noise})")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
