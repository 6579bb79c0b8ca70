"""Physics throughput: shots/s of ``simulate_shots`` by batch size, precision and threads.

Random 9-ft layouts (ten balls spread at random) with random shots (phi uniform, V0 0.5-6 m/s,
a and b in +-0.25) and full-rack breaks. Each configuration runs in its own process (Taichi's
precision and thread count are per process). Prints a table and writes JSON.

    python benchmarks/bench_physics.py [--json out.json] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from bench_common import write_json

CHILD = "--child"


def child(fp: str, sizes: list, min_time: float) -> dict:
    import numpy as np

    t0 = time.perf_counter()
    from ninepool_ti import runtime, simulate_shots
    from ninepool_ti.game import rack_nine, random_actions, random_layouts

    arch = runtime.init()
    t_init = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    n_max = max(sizes)
    balls = random_layouts(n_max, rng)
    on = np.ones((n_max, 10), bool)
    act = random_actions(n_max, rng)
    racks = np.stack([rack_nine(rng) for _ in range(n_max)])
    racks[:, 0] = np.stack([rng.uniform(0.3, 0.97, n_max), rng.uniform(0.3, 0.6, n_max)], 1)
    aim = np.degrees(np.arctan2(racks[:, 1, 1] - racks[:, 0, 1], racks[:, 1, 0] - racks[:, 0, 0]))
    brk = np.stack(
        [
            np.full(n_max, 7.0),
            aim + rng.normal(0, 0.2, n_max),
            np.zeros(n_max),
            np.zeros(n_max),
            np.zeros(n_max),
        ],
        1,
    )
    t0 = time.perf_counter()
    simulate_shots(balls[:1], on[:1], act[:1])
    t_compile = time.perf_counter() - t0
    rows = []
    for kind, (b, a) in (("random", (balls, act)), ("break", (racks, brk))):
        for n in sizes:
            simulate_shots(b[:n], on[:n], a[:n], validate_input=False)  # warm-up
            reps, elapsed, events = 0, 0.0, 0
            while elapsed < min_time or reps < 2:
                t = time.perf_counter()
                r = simulate_shots(b[:n], on[:n], a[:n], validate_input=False)
                elapsed += time.perf_counter() - t
                events += int(r.n_events.sum())
                reps += 1
            shots = reps * n
            rows.append(
                dict(
                    kind=kind,
                    n=n,
                    shots_per_s=shots / elapsed,
                    events_per_shot=events / shots,
                    us_per_event=elapsed / events * 1e6,
                    truncated=int(r.truncated.sum()),
                )
            )
    pinned = len(runtime.current()["pinned"])
    return dict(arch=arch, fp=fp, init_s=t_init, first_call_s=t_compile, pinned=pinned, rows=rows)


def run_child(fp: str, threads, sizes, min_time, cache: str | None) -> dict:
    env = dict(os.environ, NINEPOOL_FP=fp)
    if threads:
        env["NINEPOOL_THREADS"] = str(threads)
    if cache:
        env["NINEPOOL_TI_CACHE"] = cache
    cmd = [sys.executable, __file__, CHILD, fp, ",".join(map(str, sizes)), str(min_time)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main():
    if len(sys.argv) > 1 and sys.argv[1] == CHILD:
        fp, sizes, min_time = (
            sys.argv[2],
            [int(s) for s in sys.argv[3].split(",")],
            float(sys.argv[4]),
        )
        print(json.dumps(child(fp, sizes, min_time)))
        return
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--quick", action="store_true", help="fewer sizes and shorter timing")
    ap.add_argument("--threads", type=int, nargs="*", default=[None, 1], help="thread caps to run")
    args = ap.parse_args()
    sizes = [1, 64, 1024] if args.quick else [1, 64, 1024, 8192]
    min_time = 0.3 if args.quick else 1.0
    with tempfile.TemporaryDirectory() as cold:
        cold_run = run_child("f64", None, [1], 0.05, cold)  # empty kernel cache: cold compile
    warm_run = run_child("f64", None, [1], 0.05, None)
    results = dict(
        cold_compile_s=cold_run["first_call_s"],
        warm_compile_s=warm_run["first_call_s"],
        warm_init_s=warm_run["init_s"],
        pinned=bool(warm_run["pinned"]),
        arch=warm_run["arch"],
        cpu_count=os.cpu_count(),
        runs=[],
    )
    for fp in ("f64", "f32"):
        for th in args.threads:
            if fp == "f32" and th == 1:
                continue
            r = run_child(fp, th, sizes, min_time, None)
            r["threads"] = th or os.cpu_count()
            results["runs"].append(r)
    print(
        f"arch {results['arch']}, {results['cpu_count']} cores; compile: cold "
        f"{results['cold_compile_s']:.1f} s, warm {results['warm_compile_s']:.2f} s (first call); "
        f"import and init {results['warm_init_s']:.2f} s; workers "
        f"{'pinned' if results['pinned'] else 'not pinned'}"
    )
    print(f"{'fp':4} {'thr':>3} {'kind':7} {'N':>6} {'shots/s':>10} {'ev/shot':>8} {'us/event':>9}")
    for r in results["runs"]:
        for row in r["rows"]:
            print(
                f"{r['fp']:4} {r['threads']:>3} {row['kind']:7} {row['n']:>6} "
                f"{row['shots_per_s']:>10.0f} {row['events_per_shot']:>8.1f} "
                f"{row['us_per_event']:>9.2f}"
            )
    write_json(args.json, results)


if __name__ == "__main__":
    main()
