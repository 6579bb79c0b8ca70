"""End-to-end ``ninepool simulate``: wall time of the command against its kernel time.

Writes a shot file of N random 9-ft layouts (ten balls spread at random, random shots, as in
bench_physics.py), times ``python -m ninepool_ti simulate`` on it in a fresh process, then,
in this process, the phases the command runs (read and check the file, compile, the kernel
launches, the result records, the JSON) on the same file. The kernel is the floor; the
ratio end-to-end / kernel says how much the rest costs. Prints a table and writes JSON.

    python benchmarks/bench_simulate.py [--shots 50000] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np
from bench_common import write_json

from ninepool_ti import make_table
from ninepool_ti.cli import json_text
from ninepool_ti.game import random_actions, random_layouts
from ninepool_ti.io.shotfile import (
    CHUNK,
    load_shots,
    result_records,
    rule_contexts,
    run_shots,
    verdicts,
)
from ninepool_ti.physics import BALL_IDS, DEFAULT, action, validate


def shot_file(path: str, n: int, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    balls, acts = random_layouts(n, rng), random_actions(n, rng)
    shots = [
        {
            "id": f"s{k}",
            "balls": {BALL_IDS[b]: balls[k, b].tolist() for b in range(10)},
            "action": dict(zip(action.FIELDS, acts[k].tolist())),
        }
        for k in range(n)
    ]
    with open(path, "w") as f:
        json.dump({"table": "9ft", "shots": shots}, f)


def end_to_end(src: str, out: str, extra: list) -> tuple:
    """(wall s, CPU s) of the command in a fresh process."""
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "ninepool_ti", "simulate", "--input", src, "--output", out, *extra],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    wall = time.perf_counter() - t
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)


class Clock:
    """Wall and CPU seconds of each named step (``with clock("read"): ...``), summed."""

    def __init__(self):
        self.t = {}

    def __call__(self, name):
        self.name = name
        return self

    def __enter__(self):
        self.w, self.c = time.perf_counter(), time.process_time()

    def __exit__(self, *exc):
        w, c = self.t.get(self.name, (0.0, 0.0))
        self.t[self.name] = (w + time.perf_counter() - self.w, c + time.process_time() - self.c)


def phases(src: str, out: str, judge: bool) -> dict:
    """The steps of ``cmd_simulate`` and ``simulate_file``, timed one by one."""
    clock = Clock()
    with clock("read"):
        batch = load_shots(src)
        table = make_table(batch.table)
    with clock("check"):
        validate(batch.balls, batch.on_table, batch.actions, table, DEFAULT, batch.ids)
        ctxs = rule_contexts(batch) if judge else None
    with clock("compile"):
        run_shots(batch, table, [0])  # compiles the kernel (or loads it from the cache)
    records = []
    n = len(batch.ids)
    for first in range(0, n, CHUNK):
        rows = np.arange(first, min(first + CHUNK, n))
        with clock("kernel"):
            res = run_shots(batch, table, rows, validate_input=False)
        with clock("records"):
            judged = verdicts(batch, res, first, ctxs) if judge else None
            records += result_records(batch, res, judged, None, first)
    with clock("write"):  # as the command writes it
        with open(out, "w") as f:
            f.write(json_text({"table": table.name, "results": records}))
    return clock.t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--shots", type=int, default=50000)
    ap.add_argument("--rules", action="store_true", help="also judge (--rules nine-ball)")
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args()
    extra = ["--rules", "nine-ball"] if args.rules else []
    with tempfile.TemporaryDirectory() as d:
        src, out = os.path.join(d, "shots.json"), os.path.join(d, "results.json")
        shot_file(src, args.shots)
        wall = end_to_end(src, out, extra)
        t = phases(src, out, args.rules)
    row = dict(shots=args.shots, rules=args.rules, cpu_threads=os.cpu_count())
    row["end_to_end_s"], row["end_to_end_cpu_s"] = wall
    for k, (w, c) in t.items():
        row[f"{k}_s"], row[f"{k}_cpu_s"] = w, c
    row["end_to_end_over_kernel"] = wall[0] / row["kernel_s"]
    print(f"{'step':<12}{'wall s':>9}{'CPU s':>9}")
    for k in ["end_to_end", *t]:
        print(f"{k:<12}{row[k + '_s']:>9.2f}{row[k + '_cpu_s']:>9.2f}")
    ratio = row["end_to_end_over_kernel"]
    print(f"{args.shots} shots: end to end {wall[0]:.2f} s wall = {ratio:.2f} x the kernel's")
    write_json(args.json, [row])
    return 0


if __name__ == "__main__":
    sys.exit(main())
