"""A shot's result is bit-identical alone or in a batch, on 1 or 2 threads, run after run."""

import json
import subprocess
import sys

import numpy as np

from ninepool_ti import simulate_shots

FIELDS = ("final_xy", "pocket", "pocket_time", "first_hit", "n_events", "t_total", "cushion_hits")


def _same(a, b, rows_a=slice(None), rows_b=slice(None)):
    for f in FIELDS:
        x, y = getattr(a, f)[rows_a], getattr(b, f)[rows_b]
        assert np.array_equal(x, y), f


def test_alone_equals_in_a_batch_of_8192(random_batch, breaks_batch):
    balls, on, act = random_batch
    big_b = np.concatenate([np.tile(balls, (3, 1, 1)), breaks_batch[0]])[:8192]
    big_o = np.concatenate([np.tile(on, (3, 1)), breaks_batch[1]])[:8192]
    big_a = np.concatenate([np.tile(act, (3, 1)), breaks_batch[2]])[:8192]
    big = simulate_shots(big_b, big_o, big_a)
    for k in (0, 17, 2047, 6200, 8191):
        alone = simulate_shots(big_b[k : k + 1], big_o[k : k + 1], big_a[k : k + 1])
        _same(alone, big, slice(0, 1), slice(k, k + 1))
    again = simulate_shots(big_b, big_o, big_a)
    _same(big, again)


_CHILD = r"""
import os, sys, json, numpy as np
from ninepool_ti import simulate_shots
d = np.load(sys.argv[1])
r = simulate_shots(d["b"], d["o"], d["a"])
np.savez(sys.argv[2], xy=r.final_xy, t=r.t_total, ev=r.n_events, p=r.pocket)
"""


def test_one_thread_equals_two_threads(tmp_path, breaks_batch):
    balls, on, act = breaks_batch
    src = tmp_path / "in.npz"
    np.savez(src, b=balls[:256], o=on[:256], a=act[:256])
    script = tmp_path / "child.py"
    script.write_text(_CHILD)
    outs = []
    for threads in ("1", "2"):
        out = tmp_path / f"out{threads}.npz"
        env = {"NINEPOOL_THREADS": threads, "NINEPOOL_ARCH": "cpu"}
        import os

        subprocess.run(
            [sys.executable, str(script), str(src), str(out)],
            check=True,
            env={**os.environ, **env},
            capture_output=True,
        )
        outs.append(np.load(out))
    for k in ("xy", "t", "ev", "p"):
        assert np.array_equal(outs[0][k], outs[1][k]), k
    from ninepool_ti.physics import runtime

    if runtime.current()["arch"] == "cpu":  # this process: the children's arch
        here = simulate_shots(balls[:256], on[:256], act[:256])
        assert np.array_equal(here.final_xy, outs[0]["xy"])
    json.dumps(int(outs[0]["ev"].sum()))


def test_which_launches_run_serialised():
    # A single shot, or any batch in a one-thread process, runs on the calling thread; a
    # batch on several threads, and anything on CUDA, runs in parallel.
    from ninepool_ti.physics.runtime import serial_launch

    cpu2 = {"arch": "cpu", "fp": "f64", "threads": 2, "pinned": {101: 0, 102: 1}}
    assert serial_launch(1, cpu2) and not serial_launch(2, cpu2)
    assert serial_launch(64, dict(cpu2, threads=1))
    assert not serial_launch(1, dict(cpu2, arch="cuda"))
    assert serial_launch(12, cpu2, max_serial=12) and not serial_launch(13, cpu2, max_serial=12)
    # A kernel's own bound holds where the workers are pinned; unpinned, 12 at least.
    unpinned = dict(cpu2, pinned={})
    assert serial_launch(4, cpu2, max_serial=4) and not serial_launch(5, cpu2, max_serial=4)
    assert serial_launch(12, unpinned, max_serial=4) and not serial_launch(13, unpinned, 4)
    assert serial_launch(12, unpinned) and not serial_launch(20, unpinned, max_serial=16)


def test_simulate_shots_launches_the_instance_serial_launch_picks(monkeypatch, random_batch):
    import ninepool_ti.physics.shots as shots
    from ninepool_ti.physics import runtime
    from ninepool_ti.physics.runtime import serial_launch

    seen = []
    real = shots._launch

    def spy(serial, *args):
        seen.append(serial)
        return real(serial, *args)

    monkeypatch.setattr(shots, "_launch", spy)
    balls, on, act = random_batch
    runtime.init()
    most = runtime.serial_max(shots.SERIAL_MAX_SHOTS, runtime.current())
    sizes = (1, 2, most, most + 1, 64)
    for n in sizes:
        simulate_shots(balls[:n], on[:n], act[:n])
    want = [serial_launch(n, runtime.current(), shots.SERIAL_MAX_SHOTS) for n in sizes]
    assert seen == want
    if runtime.current()["arch"] == "cpu":
        assert seen[:3] == [True] * 3


def _all_arrays(r):
    out = {k: v for k, v in vars(r).items() if isinstance(v, np.ndarray)}
    if r.trace is not None:
        out.update({"trace." + k: v for k, v in vars(r.trace).items()})
    return out


def test_kept_buffers_give_the_results_of_fresh_ones(monkeypatch, random_batch, breaks_batch):
    # Calls of growing and shrinking N reuse (and grow) the kept buffers and launch without
    # Taichi's argument handling; every array equals that of a call with buffers of its own
    # launched the ordinary way, traced and noisy calls included, and no result shares memory
    # with the buffers (the later calls would have changed it).
    import ninepool_ti.physics.shots as shots
    from ninepool_ti.physics import runtime

    balls = np.concatenate([breaks_batch[0][:40], random_batch[0][:260]])
    on = np.concatenate([breaks_batch[1][:40], random_batch[1][:260]])
    act = np.concatenate([breaks_batch[2][:40], random_batch[2][:260]])
    calls = [
        (1, {}),
        (64, dict(trace=True, trace_len=200)),
        (3, dict(noise="fastfiz", seed=5)),
        (300, {}),
        (1, dict(trace=True)),
        (64, dict(noise="fastfiz", seed=5, trace=True, trace_len=16)),
        (2, {}),
    ]
    monkeypatch.setattr(shots._Buffers, "kept", None)
    kept = [simulate_shots(balls[:n], on[:n], act[:n], **kw) for n, kw in calls]
    assert shots._Buffers.kept.cap >= 300
    if runtime.current()["arch"] == "cpu":  # direct launches are built on the CPU only
        assert any(d is not None for d in shots._DIRECT.values())
    monkeypatch.setattr(shots._Buffers, "get", classmethod(lambda cls, n, fp: cls(n, fp)))
    monkeypatch.setattr(shots, "_DIRECT", {})
    monkeypatch.setattr(runtime.DirectLaunch, "build", classmethod(lambda cls, k, a: None))
    for (n, kw), a in zip(calls, kept):
        b = simulate_shots(balls[:n], on[:n], act[:n], **kw)
        xa, xb = _all_arrays(a), _all_arrays(b)
        assert xa.keys() == xb.keys() and len(a) == n
        for k in xa:
            assert xa[k].dtype == xb[k].dtype and np.array_equal(xa[k], xb[k]), (n, k)
    assert sum(int(r.n_ball_ball.sum()) for r in kept) > 0
    assert kept[1].trace.length.max() > 1


def test_a_kept_launch_context_carries_each_calls_new_shots(random_batch, breaks_batch):
    # Calls of one batch size on the kept buffers reuse one launch context (no argument is set
    # again); each still simulates its own shots: one shot, two, and single-shot breaks, one
    # call after another, equal the same shots in one batch.
    import ninepool_ti.physics.shots as shots

    balls = np.concatenate([breaks_batch[0][:20], random_batch[0][:60]])
    on = np.concatenate([breaks_batch[1][:20], random_batch[1][:60]])
    act = np.concatenate([breaks_batch[2][:20], random_batch[2][:60]])
    whole = simulate_shots(balls, on, act)
    for d in shots._DIRECT.values():  # earlier tests' contexts do not count
        if d is not None:
            d._ctx.clear()
    for n in (1, 2):
        for k in range(0, len(balls) - n + 1, n):
            r = simulate_shots(balls[k : k + n], on[k : k + n], act[k : k + n])
            _same(r, whole, slice(None), slice(k, k + n))
    direct = [d for d in shots._DIRECT.values() if d is not None]
    if direct:  # this Taichi has the internals DirectLaunch uses
        assert all(len(d._ctx) <= 64 for d in direct)
        assert sum(len(d._ctx) for d in direct) < 20  # reused, not one per call


def test_batches_above_the_kept_size_get_buffers_of_their_own(monkeypatch, random_batch):
    import ninepool_ti.physics.shots as shots

    balls, on, act = random_batch
    monkeypatch.setattr(shots._Buffers, "kept", None)
    small = simulate_shots(balls[:40], on[:40], act[:40])
    kept = shots._Buffers.kept
    assert kept.cap == 64  # the smallest kept size
    monkeypatch.setattr(shots, "KEEP_MAX_SHOTS", 64)
    big = simulate_shots(balls[:100], on[:100], act[:100])
    assert shots._Buffers.kept is kept  # not grown, not replaced
    _same(small, big, slice(None), slice(0, 40))


def test_task_stride_gives_small_batches_tasks_of_their_own():
    # Taichi 1.7 hands its CPU threads tasks of 512 loop iterations: a stride of 512 makes
    # each shot a task; larger batches get fewer iterations per shot (about 32 tasks per
    # thread), and CUDA always 1.
    from ninepool_ti.physics.runtime import TASK_ITEMS, task_stride

    cpu2 = {"arch": "cpu", "fp": "f64", "threads": 2}
    assert task_stride(13, cpu2) == TASK_ITEMS == 512
    assert task_stride(64, cpu2) == 512
    for n in (64, 100, 256, 1000, 8192, 50_000):
        s = task_stride(n, cpu2)
        assert s >= 1 and TASK_ITEMS % s == 0
        tasks = -(-n * s // TASK_ITEMS)
        assert tasks >= min(n, 32 * 2)  # enough tasks for both threads and load balance
        assert n * s < 2**31
    assert task_stride(10**6, cpu2) == 1
    assert task_stride(64, dict(cpu2, arch="cuda")) == 1


def test_task_spread_deals_every_item_once_and_mixes_any_contiguous_range():
    import math

    from ninepool_ti.physics.runtime import task_spread

    cpu2 = {"arch": "cpu", "fp": "f64", "threads": 2}
    for n in (3, 4, 64, 100, 1000, 1024, 8192, 50_000):
        p = task_spread(n, cpu2)
        assert 1 <= p < n and math.gcd(p, n) == 1
        order = np.arange(n, dtype=np.int64) * p % n
        assert np.array_equal(np.sort(order), np.arange(n))  # a permutation
        # Costly items first (half the batch): each thread's half of the loop meets about as
        # many of them as the other's.
        costly = order < n // 2
        first = costly[: n // 2].sum()
        assert abs(first - (n // 2 - first)) <= max(2, n // 20), (n, first)
    assert task_spread(2, cpu2) == task_spread(1, cpu2) == 1
    assert task_spread(1024, dict(cpu2, arch="cuda")) == 1


def test_results_do_not_depend_on_the_spread(monkeypatch, random_batch, breaks_batch):
    import ninepool_ti.physics.shots as shots
    from ninepool_ti.physics import runtime

    balls = np.concatenate([breaks_batch[0][:20], random_batch[0][:80]])
    on = np.concatenate([breaks_batch[1][:20], random_batch[1][:80]])
    act = np.concatenate([breaks_batch[2][:20], random_batch[2][:80]])
    assert len(balls) > runtime.serial_max(shots.SERIAL_MAX_SHOTS, runtime.current())  # parallel
    base = simulate_shots(balls, on, act, trace=True, trace_len=64)
    for spread in (1, 7, 99):
        monkeypatch.setattr(runtime, "task_spread", lambda n, now, p=spread: p)
        r = simulate_shots(balls, on, act, trace=True, trace_len=64)
        for k, v in _all_arrays(base).items():
            assert np.array_equal(v, _all_arrays(r)[k]), (spread, k)


def test_results_do_not_depend_on_the_stride(monkeypatch, random_batch, breaks_batch):
    # Every stride visits each shot once (only the first iteration of its block works).
    import ninepool_ti.physics.shots as shots
    from ninepool_ti.physics import runtime

    balls = np.concatenate([breaks_batch[0][:20], random_batch[0][:80]])
    on = np.concatenate([breaks_batch[1][:20], random_batch[1][:80]])
    act = np.concatenate([breaks_batch[2][:20], random_batch[2][:80]])
    base = None
    for stride in (1, 3, 512):
        monkeypatch.setattr(runtime, "task_stride", lambda n, now, s=stride: s)
        r = simulate_shots(balls, on, act, trace=True, trace_len=64)
        if base is None:
            base = r
        for k, v in _all_arrays(base).items():
            assert np.array_equal(v, _all_arrays(r)[k]), (stride, k)
    assert len(balls) > runtime.serial_max(shots.SERIAL_MAX_SHOTS, runtime.current())  # parallel
