"""Gymnasium throughput: env steps/s of ``ninepool/NineBallRunOut-v0``, the batched vector env
(one ``simulate_shots`` launch per step) against ``SyncVectorEnv`` over the single env.

A random agent (actions sampled from the space, seeded): most shots miss, so about every other
step of a table is a reset step that plays a break (Gymnasium's next-step autoreset), and
breaks (about 79 events) cost several random shots (about 17). Steps/s counts every table's
step, reset steps included, the same way for both. The two are stepped in turns, so that on a
shared machine they see the same load. Prints a table and writes JSON.

The last column is the ceiling this machine puts on the ratio: the sync env's time per table
step over the vector env's time inside its kernel launches per table step, which is what the
vector env would take with no host code at all. Where it is below a target, no host-side work
can reach that target: only cheaper physics or more parallel hardware can.

    python benchmarks/bench_env.py [--sizes 1 64 1024] [--action shot|macro]
        [--observation balls|planes] [--no-copy] [--min-time 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import functools
import time

import gymnasium as gym
import numpy as np
from bench_common import write_json

import ninepool_ti.envs  # noqa: F401  (registers the environment)

ENV_ID = "ninepool/NineBallRunOut-v0"


class LaunchClock:
    """Seconds inside the Taichi kernels' launches (the physics, ``shots._launch``, and Omega(s)
    for ``--action macro``, ``omega_kernel``), charged to the Timer whose step is running."""

    def __init__(self):
        from ninepool_ti.game.omega import kernel as omega
        from ninepool_ti.physics import shots

        self.owner = None
        shots._launch = self._timed(shots._launch)
        omega.omega_kernel = self._timed(omega.omega_kernel)

    def _timed(self, launch):
        @functools.wraps(launch)  # the kernel's module names its compile-cache mark
        def timed(*args, **kwargs):
            t = time.perf_counter()
            try:
                return launch(*args, **kwargs)
            finally:
                if self.owner is not None:
                    self.owner.kernel += time.perf_counter() - t
                    self.owner.launches += 1

        return timed


CLOCK = None


class Timer:
    """A random agent on ``envs``, timed step by step (reset and one warm-up step untimed)."""

    def __init__(self, envs, seed: int = 0):
        self.envs = envs
        envs.reset(seed=seed)
        envs.action_space.seed(seed)
        envs.step(envs.action_space.sample())  # warm-up: compiles, first breaks
        self.steps, self.elapsed, self.kernel, self.launches = 0, 0.0, 0.0, 0

    def step(self):
        a = self.envs.action_space.sample()
        CLOCK.owner = self
        try:
            t = time.perf_counter()
            self.envs.step(a)
            self.elapsed += time.perf_counter() - t
        finally:
            CLOCK.owner = None
        self.steps += 1

    def per_table(self, seconds: float) -> float:
        """``seconds`` over this Timer's table steps, in microseconds."""
        return 1e6 * seconds / (self.envs.num_envs * self.steps)

    @property
    def rate(self) -> float:
        """Table steps per second."""
        return self.envs.num_envs * self.steps / self.elapsed


def race(a: Timer, b: Timer, min_time: float):
    """Step both in turns, each until it has run ``min_time`` s and 2 steps: on a shared
    machine both then see the same load."""
    while min(a.elapsed, b.elapsed) < min_time or min(a.steps, b.steps) < 2:
        for t in (a, b):
            if t.elapsed < min_time or t.steps < 2:
                t.step()


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024])
    p.add_argument("--action", choices=["shot", "macro"], default="shot")
    p.add_argument("--observation", choices=["balls", "planes"], default="balls")
    p.add_argument("--noise", default="fastfiz")
    p.add_argument(
        "--no-copy",
        action="store_true",
        help="both envs hand back their own observation arrays (copy=False) instead of copies",
    )
    p.add_argument("--min-time", type=float, default=3.0, help="seconds timed per cell (3)")
    p.add_argument("--json", help="write the results here")
    args = p.parse_args(argv)
    kw = dict(action=args.action, observation=args.observation, noise=args.noise)
    global CLOCK
    CLOCK = CLOCK or LaunchClock()
    rows = []
    print(
        f"{'N':>6} {'vector steps/s':>15} {'sync steps/s':>13} {'ratio':>7}"
        f" {'vector kernel us/table':>23} {'sync us/step (kernel)':>22} {'ceiling':>8}"
    )
    for n in args.sizes:
        copy = dict(copy=False) if args.no_copy else {}
        vec = gym.make_vec(
            ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **copy, **kw
        )
        sync = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="sync", vector_kwargs=copy, **kw)
        v, s = Timer(vec), Timer(sync)
        race(v, s, args.min_time)
        vk, sk, st = v.per_table(v.kernel), s.per_table(s.kernel), s.per_table(s.elapsed)
        rows.append(
            dict(
                n=n,
                vector=v.rate,
                sync=s.rate,
                ratio=v.rate / s.rate,
                vector_steps=v.steps,
                sync_steps=s.steps,
                vector_launches=v.launches,
                sync_launches=s.launches,
                vector_kernel_us_per_table=vk,
                sync_us_per_step=st,
                sync_kernel_us_per_step=sk,
                ceiling=st / vk,
            )
        )
        print(
            f"{n:>6} {v.rate:>15,.0f} {s.rate:>13,.0f} {v.rate / s.rate:>6.1f}x"
            f" {vk:>23.1f} {f'{st:.0f} ({sk:.0f})':>22} {st / vk:>7.1f}x",
            flush=True,
        )
        vec.close()
        sync.close()
    write_json(
        args.json, dict(options=dict(kw, copy=not args.no_copy), rows=rows, numpy=np.__version__)
    )
    return rows


if __name__ == "__main__":
    main()
