"""Paired comparison of agents on the run-out protocol: the same games for every agent.

Every agent plays games 0..N-1 of one seed (the same breaks, the same noise stream per game),
so two agents can be compared game by game: the exact McNemar test counts the games only one
of them ran out. With a few points between players at ~15% (fastfiz noise), 200 games give
intervals wider than the gap; a paired test on 1,000 games can tell them apart.

    python benchmarks/compare_agents.py --agents mcts greedy --noise fastfiz --games 1000
    python benchmarks/compare_agents.py --agents mcts greedy:sweep=true --games 200

An agent is a registered name, optionally with options (``ninepool_ti.agents.parse_spec``):
``greedy:sweep=true,top=8``.
The first agent is compared with each of the others: the games only one of them ran out
(exact McNemar) and the ratio of their run-out rates with a paired bootstrap interval (games
resampled together). Prints a table, writes JSON (per-game outcomes included) and, with
``--png``, the paper's Fig. 6: the distribution of balls pocketed in a row, agents side by side;
with ``--continuation``, position play stage by stage: of the games with k balls down in a row
and their rack still to play, the share that pocketed another (the first stage is the first
shot after the break, later ones the shots the player's own previous shot left).

    python benchmarks/compare_agents.py --agents rl mcts greedy --games 1000 --seed 2026 \\
        --json compare.json --png compare.png
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np
from bench_common import write_json


def mcnemar(a, b):
    """Exact two-sided McNemar test: (games only a ran out, only b, p-value)."""
    a, b = np.asarray(a, bool), np.asarray(b, bool)
    only_a, only_b = int((a & ~b).sum()), int((b & ~a).sum())
    m, k = only_a + only_b, min(only_a, only_b)
    p = min(1.0, 2 * sum(math.comb(m, i) for i in range(k + 1)) / 2**m) if m else 1.0
    return only_a, only_b, p


def ratio_ci(a, b, draws: int = 4000, seed: int = 0):
    """(rate(a) / rate(b), 95% paired bootstrap interval): the same resampled games for both."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(a), size=(draws, len(a)))
    ra, rb = a[idx].mean(1), b[idx].mean(1)
    ok = rb > 0
    ratios = ra[ok] / rb[ok]
    if b.mean() > 0:
        point = a.mean() / b.mean()
    else:  # no run-out for the second: infinitely better, or no evidence at all
        point = float("inf") if a.mean() > 0 else float("nan")
    if not ok.any():
        return point, (float("nan"), float("nan"))
    lo, hi = np.quantile(ratios, [0.025, 0.975])
    return float(point), (float(lo), float(hi))


def summaries(rows, games: int, noise: str) -> list:
    """The agent rows as ``ninepool eval`` summarises a player (``ninepool_ti.io.plots`` draws
    those): each with its Fig. 6 histogram, balls pocketed in a row, run-outs last."""
    out = []
    for r in rows:
        hist = np.zeros(10, np.int64)
        for pocketed, ran_out in zip(r["pocketed"], r["run_out"]):
            hist[9 if ran_out else min(pocketed, 8)] += 1  # as game.runout.evaluate bins them
        out.append(dict(r, consecutive_hist=hist.tolist(), noise=noise, games=games))
    return out


def main():
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--agents", nargs="+", default=["mcts", "greedy"])
    ap.add_argument("--games", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--noise", default="fastfiz", help="none, fastfiz, fastfiz*0.5")
    ap.add_argument("--json")
    ap.add_argument("--png", help="the Fig. 6 distribution of balls in a row")
    ap.add_argument(
        "--continuation",
        metavar="PNG",
        help="position play stage by stage: the share of games with k balls down in a row"
        " (their rack still to play) that pocketed another, with 95%% intervals",
    )
    ap.add_argument(
        "--side-by-side",
        type=int,
        default=1,
        metavar="B",
        help="play B games at a time, their searches' calls merged (ninepool_ti.game.play_runs):"
        " the same games; ms/decision is then wall time over decisions, compilation left"
        " out (default 1)",
    )
    ap.add_argument(
        "--labels",
        nargs="+",
        help="names for the agents in the table and figure (with --merge: one per merged agent)",
    )
    ap.add_argument(
        "--merge",
        nargs="+",
        metavar="JSON",
        help="play nothing: compare the agents of earlier JSONs (same games, seed and noise)",
    )
    args = ap.parse_args()
    check_outputs(args)
    if args.merge:
        rows = merge(args)
    else:
        if len(args.agents) < 2 or args.games < 1:
            raise SystemExit("give at least two agents and a positive number of games")
        if args.labels and len(args.labels) != len(args.agents):
            raise SystemExit("give one label per agent")
        if args.side_by_side < 1:
            raise SystemExit("--side-by-side must be at least 1")
        if args.side_by_side > args.games:
            print(
                f"note: --side-by-side {args.side_by_side} is more than --games {args.games}: "
                f"the {args.games} game(s) run at once",
                file=sys.stderr,
            )
        rows = play(args)
    report(args, rows)


def check_outputs(args) -> None:
    """Every output is checked before the first game: a bad path must not cost the games."""
    from ninepool_ti.errors import InputError
    from ninepool_ti.io.outputs import check_output

    for option, path, suffix in (
        ("--json", args.json, ".json"),
        ("--png", args.png, ".png"),
        ("--continuation", args.continuation, ".png"),
    ):
        if path is not None:
            try:
                check_output(path, option, (suffix,))
            except InputError as e:
                raise SystemExit(f"compare_agents.py: {e}") from None


def merge(args) -> list:
    """The agent rows of earlier runs, which must share games, seed and noise (their values
    replace the command line's). A row whose player (``spec``) and game-by-game outcomes
    repeat an earlier row's is the same player replayed (a second run's partner): kept once."""
    from ninepool_ti.game.runout import wilson

    rows, key = [], None
    for path in args.merge:
        try:
            with open(path) as f:
                d = json.load(f)
        except (OSError, ValueError) as e:
            raise SystemExit(f"{path}: cannot read it as JSON: {e}") from None
        if isinstance(d, dict) and isinstance(d.get("evaluation"), dict):
            d = d["evaluation"]  # a weights file's provenance JSON (learn.weights --eval)
        if not isinstance(d, dict) or not {"games", "seed", "noise", "agents"} <= set(d):
            raise SystemExit(f"{path}: not a compare_agents.py JSON (games, seed, noise, agents)")
        here = (d["games"], d["seed"], d["noise"])
        if key is not None and here != key:
            raise SystemExit(f"{path}: games/seed/noise {here} differ from {key}")
        key = here
        for r in d["agents"]:
            outcomes = [r.get(f) for f in ("run_out", "pocketed")]
            if not all(isinstance(o, list) and len(o) == d["games"] for o in outcomes):
                raise SystemExit(
                    f"{path}: agent {r.get('agent')!r} has no game-by-game outcomes (run_out"
                    f" and pocketed, {d['games']} each); --merge needs the JSONs"
                    " compare_agents.py writes"
                )
            k = int(sum(bool(x) for x in r["run_out"]))  # the rate as the games give it
            r = dict(r, run_out_rate=k / d["games"], run_out_ci95=wilson(k, d["games"]))
            if not any(_player(q) == _player(r) for q in rows):
                rows.append(r)
    args.games, args.seed, args.noise = key
    if len(rows) < 2:
        raise SystemExit("the JSONs hold fewer than two agents")
    labels = getattr(args, "labels", None)
    if labels:
        if len(labels) != len(rows):
            names = ", ".join(r["agent"] for r in rows)
            raise SystemExit(
                f"give one label per merged agent: {len(rows)} ({names}), not {len(labels)}"
            )
        rows = [dict(r, agent=label) for r, label in zip(rows, labels)]
    return rows


def _player(row: dict) -> tuple:
    """What makes two rows the same player: its spec and its game-by-game outcomes."""
    return row.get("spec", row["agent"]), row["run_out"], row.get("pocketed")


def play(args) -> list:

    from tqdm import tqdm

    from ninepool_ti import make_table
    from ninepool_ti.agents import make_agent
    from ninepool_ti.game import play_run, play_runs, wilson

    table = make_table("9ft")
    noise = None if args.noise == "none" else args.noise
    rows = []
    for j, spec in enumerate(args.agents):
        agent = make_agent(spec, noise=noise)  # the planners plan for the noise
        out, dts, pocketed = [], [], []
        t = time.perf_counter()
        if args.side_by_side > 1:
            bar = tqdm(total=args.games, desc=spec, unit="game", leave=False)
            played = play_runs(
                agent,
                range(args.games),
                args.seed,
                noise,
                table,
                args.side_by_side,
                on_game=lambda r, bar=bar: bar.update(1),
            )
            bar.close()
        else:
            played = (
                play_run(agent, g, args.seed, noise, table)
                for g in tqdm(range(args.games), desc=spec, unit="game", leave=False)
            )
        for r in played:
            out.append(bool(r.run_out))
            pocketed.append(int(r.pocketed))
            dts += r.decision_s
        k = int(sum(out))
        rows.append(
            dict(
                agent=args.labels[j] if args.labels else spec,
                spec=spec,
                run_out_rate=k / args.games,
                run_out_ci95=wilson(k, args.games),
                mean_decision_ms=1e3 * float(np.mean(dts)) if dts else 0.0,
                wall_s=time.perf_counter() - t,
                run_out=out,
                pocketed=pocketed,
            )
        )
    return rows


def report(args, rows) -> None:
    print(f"{args.games} games, seed {args.seed}, noise {args.noise}")
    print(f"{'agent':<28} {'run-out':>8} {'95% CI':>16} {'ms/decision':>12}")
    for r in rows:
        lo, hi = r["run_out_ci95"]
        ms = r.get("mean_decision_ms")
        print(
            f"{r['agent']:<28} {r['run_out_rate']:>8.1%} {f'[{lo:.1%}, {hi:.1%}]':>16} "
            f"{'' if ms is None else f'{ms:.0f}':>12}"
        )
    tests = []
    for r in rows[1:]:
        only_a, only_b, p = mcnemar(rows[0]["run_out"], r["run_out"])
        ratio, (lo, hi) = ratio_ci(rows[0]["run_out"], r["run_out"])
        tests.append(
            dict(
                first=rows[0]["agent"],
                other=r["agent"],
                only_first=only_a,
                only_other=only_b,
                p_value=p,
                ratio=ratio,
                ratio_ci95=[lo, hi],
            )
        )
        print(
            f"{rows[0]['agent']} vs {r['agent']}: only the first ran out {only_a} games, only "
            f"the other {only_b}; exact McNemar p = {p:.2g}; ratio {ratio:.2f} [{lo:.2f}, {hi:.2f}]"
        )
    write_json(
        args.json,
        {
            "games": args.games,
            "seed": args.seed,
            "noise": args.noise,
            "agents": rows,
            "paired_tests": tests,
        },
    )
    if args.png or args.continuation:
        from ninepool_ti.io.plots import plot_continuation, plot_hist

        drawn = summaries(rows, args.games, args.noise)
        games = f"{args.games} paired games, seed {args.seed}, noise {args.noise}"
        if args.png:
            plot_hist(drawn, args.png, title=games)
        if args.continuation:
            plot_continuation(drawn, args.continuation, title=f"Position play: {games}")


if __name__ == "__main__":
    main()
