"""``make demo``'s shot pictures: a break and a fan of shots after it, with a results file."""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from ninepool_ti.game.racks import rack_nine
from ninepool_ti.io.render import shot_picture
from ninepool_ti.io.shotfile import shot_summary
from ninepool_ti.physics.shots import simulate_shots


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="out/demo", help="output folder (out/demo)")
    p.add_argument("--seed", type=int, default=3)
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    rack = rack_nine(rng)
    rack[0] = [0.45, 0.5]
    aim = np.degrees(np.arctan2(*(rack[1] - rack[0])[::-1]))
    balls = rack[None].repeat(1, 0)
    on = np.ones((1, 10), bool)
    t0 = time.perf_counter()
    brk = simulate_shots(balls, on, np.array([[7.0, aim, 0.0, 0.0, 0.1]]), trace=True)
    t_first = time.perf_counter() - t0
    shot_picture(balls, on, brk, 0, f"break: V0=7.0 phi={aim:.1f}").save(f"{args.out}/break.png")
    after = brk.final_xy[0].copy()
    left = brk.on_table[0].copy()
    if not left[0]:
        after[0], left[0] = [0.635, 0.6], True
    # A fan of shots at the lowest ball from where the break left the cue ball.
    target = int(np.nonzero(left[1:])[0][0]) + 1
    d = after[target] - after[0]
    base = np.degrees(np.arctan2(d[1], d[0]))
    spec = [
        (2.0, base, 0, 0, 0),
        (2.0, base + 1.5, 0, 0, -0.4),
        (3.0, base - 1.5, 0, 0.3, 0.3),
        (1.2, base + 3.0, 0, 0, 0.2),
    ]
    acts = np.array(spec, dtype=float)
    k = len(acts)
    bb = np.repeat(after[None], k, 0)
    oo = np.repeat(left[None], k, 0)
    t0 = time.perf_counter()
    res = simulate_shots(bb, oo, acts, trace=True)
    t_batch = time.perf_counter() - t0
    summaries = []
    for i in range(k):
        a = acts[i]
        title = f"shot {i}: V0={a[0]:.1f} phi={a[1]:.1f} a={a[3]:.1f} b={a[4]:.1f}"
        shot_picture(bb, oo, res, i, title).save(f"{args.out}/shot_{i}.png")
        summaries.append({"id": f"shot_{i}", **shot_summary(res, i)})
    with open(f"{args.out}/results.json", "w") as f:
        json.dump({"break": shot_summary(brk, 0), "shots": summaries}, f, indent=1)
    print(
        f"break: {brk.n_events[0]} events, "
        f"pocketed {[p['ball'] for p in shot_summary(brk, 0)['pocketed']]}"
        f" (first call incl. compile {t_first:.1f} s)"
    )
    for s in summaries:
        print(
            f"{s['id']}: first hit {s['first_ball_hit']}, pocketed "
            f"{[p['ball'] + '->' + p['pocket'] for p in s['pocketed']]}"
        )
    print(f"{k} shots in one batch: {t_batch * 1e3:.1f} ms; pictures in {args.out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
