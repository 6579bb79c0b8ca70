"""Planner throughput on nine-ball: decisions/s and where a decision's time goes, by batch K.

For each K in {1, 16, 64} the pure-search player (heuristic evaluator) decides on the same
post-break positions. Time is split into physics (the simulate_shots kernel calls), Omega(s')
(omega.macros_batch for the simulated outcomes: its kernel and host code), the rest of the
game logic (rules, actions, next states), evaluator (q and policy) and the planner's own
bookkeeping (the rest: search/). Each K runs ``--repeats`` times, interleaved, and the table
shows the medians. Also the planner's cost per trial on a game that costs nothing (NullGame),
and Omega(s) alone, numpy against kernel. Prints tables and writes JSON.

    python benchmarks/bench_search.py [--json out.json] [--positions 12] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from bench_common import write_json


class Clock:
    def __init__(self):
        self.t = {"physics": 0.0, "omega": 0.0, "game": 0.0, "evaluator": 0.0}
        self.depth = dict.fromkeys(self.t, 0)

    def wrap(self, obj, name, key):
        """Time ``obj.name`` (a method or a module's function) under ``key``; returns the
        original, to put back. A call made inside another call timed under the same key
        (NineBall.simulate_batch calls simulate) is counted once, in the outer one."""
        f = getattr(obj, name)

        def timed(*a, **kw):
            if self.depth[key]:
                return f(*a, **kw)
            self.depth[key] += 1
            t = time.perf_counter()
            try:
                return f(*a, **kw)
            finally:
                self.t[key] += time.perf_counter() - t
                self.depth[key] -= 1

        setattr(obj, name, timed)
        return f


class NullGame:
    """8 macros, 5-d micros; a trial costs nothing: reward tanh(micro 0), and about 15% of
    rows reach a non-terminal next state, like a legal pot (micro 1 is 0.3 N(0, 1) around
    the policy's 0, and P(0.3 z > 0.31) = 15%)."""

    def __init__(self):
        from search import MicroSpace

        self.micro_space = MicroSpace(np.full(5, -1.0), np.full(5, 1.0), np.full(5, 0.3))
        self.omega = tuple(range(8))

    def macros(self, state):
        return self.omega

    def simulate_batch(self, state, macros, micros):
        k = len(micros)
        return [state] * k, np.tanh(micros[:, 0]), micros[:, 1] < 0.31

    def simulate(self, state, macro, micros):
        return self.simulate_batch(state, [macro] * len(micros), micros)


class NullEvaluator:
    def q(self, states, macros_per_state):
        return [np.zeros(len(m)) for m in macros_per_state]

    def policy(self, state, macros):
        return np.zeros((len(macros), 5))


def main():
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--json")
    ap.add_argument("--positions", type=int, default=12)
    ap.add_argument("--max-steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3, help="runs per K (the median is shown)")
    args = ap.parse_args()
    if args.repeats < 1:
        ap.error("--repeats must be at least 1")

    import ninepool_ti.game.search_game as adapter
    from ninepool_ti import make_table
    from ninepool_ti.game import HeuristicEvaluator, random_break
    from search import SearchConfig, plan

    table = make_table("9ft")
    states = []
    g = 0
    while len(states) < args.positions:
        s, _ = random_break(np.random.default_rng([5, g]), table)
        g += 1
        if s.on_table[0] and s.ball_on > 0:
            states.append(s)
    # Warm up the kernels: physics, and both variants of the Omega kernel (serial for a few
    # states, parallel for more: aim_kernel.SERIAL_MAX_STATES).
    from ninepool_ti.game import macros_batch
    from ninepool_ti.game.omega.kernel import SERIAL_MAX_STATES
    from ninepool_ti.physics import runtime

    runtime.init()
    for s in (1, runtime.serial_max(SERIAL_MAX_STATES, runtime.current()) + 1):
        lay = np.repeat(states[0].balls[None], s, 0)
        macros_batch(lay, np.repeat(states[0].on_table[None], s, 0), table, backend="kernel")
    # ... and both physics instances (a single shot runs serialised: runtime.serial_launch).
    for n in (1, 8):
        adapter.simulate_shots(
            np.repeat(states[0].balls[None], n, 0),
            np.repeat(states[0].on_table[None], n, 0),
            np.tile([[2.0, 0.0, 0.0, 0.0, 0.0]], (n, 1)),
            table=table,
        )
    warm = adapter.NineBall(table)
    plan(
        warm,
        HeuristicEvaluator(),
        warm.root(states[0].balls, states[0].on_table),
        SearchConfig(batch_size=8, max_trials=16),
        rng=0,
    )

    def one_run(k):
        clock = Clock()
        real_sim = clock.wrap(adapter, "simulate_shots", "physics")
        real_om = clock.wrap(adapter, "macros_batch", "omega")
        ev = HeuristicEvaluator()
        clock.wrap(ev, "q", "evaluator")
        clock.wrap(ev, "policy", "evaluator")
        games = []
        for s in states:
            game = adapter.NineBall(table)
            # What the planner calls (simulate_batch), and what that calls (simulate).
            clock.wrap(game, "simulate", "game")
            clock.wrap(game, "simulate_batch", "game")
            clock.wrap(game, "macros", "game")  # Omega(s) at the root: game logic too
            games.append((game, game.root(s.balls, s.on_table)))
        # Only the plan calls are timed (not making the games above).
        trials, total = 0, 0.0
        for i, (game, root) in enumerate(games):
            t0 = time.perf_counter()
            d = plan(game, ev, root, SearchConfig(batch_size=k, max_steps=args.max_steps), rng=i)
            total += time.perf_counter() - t0
            trials += d.num_trials
        adapter.simulate_shots, adapter.macros_batch = real_sim, real_om
        phys = clock.t["physics"]
        omega = clock.t["omega"]
        game_logic = clock.t["game"] - phys - omega
        evalr = clock.t["evaluator"]
        planner = total - clock.t["game"] - evalr
        return dict(
            K=k,
            decisions_per_s=len(states) / total,
            trials_per_decision=trials / len(states),
            ms_per_decision=total / len(states) * 1e3,
            share_physics=phys / total,
            share_omega=omega / total,
            share_game_logic=game_logic / total,
            share_evaluator=evalr / total,
            share_planner=planner / total,
            planner_us_per_trial=planner / trials * 1e6,
        )

    # Repeats interleaved over K, and the median of each column: this machine is shared.
    runs = {k: [] for k in (1, 16, 64)}
    for _ in range(args.repeats):
        for k in runs:
            runs[k].append(one_run(k))
    rows = [{c: float(np.median([r[c] for r in runs[k]])) for c in runs[k][0]} for k in runs]
    for r in rows:
        r["K"] = int(r["K"])
    # The planner alone: its bookkeeping on a game and evaluator that cost nothing, in us per
    # trial. What any game pays on top of its own simulate and evaluator.
    null = {}
    for k in runs:
        best = np.inf
        for _ in range(3):
            t, n = time.perf_counter(), 0
            for i in range(40):
                d = plan(NullGame(), NullEvaluator(), 0, SearchConfig(batch_size=k), rng=i)
                n += d.num_trials
            best = min(best, (time.perf_counter() - t) / n * 1e6)
        null[k] = best
    # Omega(s) alone, batched over states (the aiming layer), by backend.
    from ninepool_ti.game import random_layouts

    lay = random_layouts(256, np.random.default_rng(0), table)
    on = np.ones((256, 10), bool)
    aim = {}
    for backend in ("numpy", "kernel"):
        aim[backend] = {}
        for s in (1, 16, 64, 256):
            t = time.perf_counter()
            reps = max(2, 512 // s)
            for _ in range(reps):
                macros_batch(lay[:s], on[:s], table, max_per_state=8, backend=backend)
            aim[backend][s] = s * reps / (time.perf_counter() - t)
    print("Omega(s) states/s by batch S (max 8 macros a state):")
    print(f"{'S':>5} {'numpy':>9} {'kernel':>9} {'ratio':>6}")
    for s in aim["numpy"]:
        a, b = aim["numpy"][s], aim["kernel"][s]
        print(f"{s:>5} {a:>9,.0f} {b:>9,.0f} {b / a:>5.1f}x")
    print(
        f"Nine-ball decisions, median of {args.repeats} runs, column by column (so a row's "
        "shares need not sum to 100%):"
    )
    print(
        f"{'K':>3} {'dec/s':>7} {'trials':>7} {'ms/dec':>8} {'physics':>8} {'omega':>6} "
        f"{'rules+':>6} {'eval':>6} {'planner':>8} {'us/trial':>8} {'null game':>9}"
    )
    for r in rows:
        print(
            f"{r['K']:>3} {r['decisions_per_s']:>7.2f} {r['trials_per_decision']:>7.0f} "
            f"{r['ms_per_decision']:>8.0f} {r['share_physics']:>8.1%} {r['share_omega']:>6.1%} "
            f"{r['share_game_logic']:>6.1%} {r['share_evaluator']:>6.1%} "
            f"{r['share_planner']:>8.1%} {r['planner_us_per_trial']:>8.1f} "
            f"{null[r['K']]:>9.1f}"
        )
    print(
        "planner: search/ itself, outside the game (physics, Omega, rules) and the evaluator; "
        "us/trial: its cost per trial here; null game: the same on a game that costs nothing"
    )
    write_json(
        args.json,
        {
            "positions": len(states),
            "max_steps": args.max_steps,
            "repeats": args.repeats,
            "rows": rows,
            "runs": runs,
            "null_game_planner_us_per_trial": null,
            "omega_states_per_s": aim,
        },
    )


if __name__ == "__main__":
    main()
