"""Taichi's CPU workers are pinned apart (physics/pinning.py): the threads pinned are the ones
that run a parallel launch, each on CPUs of its own, and results are the same unpinned."""

import json
import os
import subprocess
import sys

import pytest


def _can_pin() -> bool:
    try:
        os.sched_setaffinity(0, os.sched_getaffinity(0))  # allowed here (not in every sandbox)
    except (AttributeError, OSError):
        return False
    return len(os.sched_getaffinity(0)) >= 2 and os.path.exists("/proc/self/schedstat")


pytestmark = pytest.mark.skipif(
    not _can_pin(),
    reason="pinning needs Linux's per-thread affinity and CPU times, and at least two CPUs",
)

_CHILD = r"""
import hashlib, json, os, sys, threading, numpy as np
from ninepool_ti import runtime, simulate_shots
from ninepool_ti.game import random_actions, random_layouts
from ninepool_ti.physics import pinning
exec(sys.argv[1])  # a test's changes, before init
old = set(int(t) for t in os.listdir("/proc/self/task"))
runtime.init()
def ns():
    out = {}
    for t in os.listdir("/proc/self/task"):
        with open(f"/proc/self/task/{t}/schedstat") as f:
            out[int(t)] = int(f.read().split()[0])
    return out
rng = np.random.default_rng(5)
balls, act = random_layouts(2048, rng), random_actions(2048, rng)
on = np.ones((2048, 10), bool)
simulate_shots(balls[:64], on[:64], act[:64])  # compiled before the count
before = ns()
r = simulate_shots(balls, on, act)
after = ns()
main = threading.get_native_id()
ran = sorted(t for t in after if t not in old and after[t] - before.get(t, 0) > 0)
print(json.dumps(dict(
    pinned={str(t): list(c) for t, c in runtime.current()["pinned"].items()},
    affinity={t: sorted(os.sched_getaffinity(int(t))) for t in os.listdir("/proc/self/task")},
    ran=ran, main=main, cpus=sorted(os.sched_getaffinity(0)), seen=SEEN,
    digest=hashlib.sha256(r.final_xy.tobytes() + r.n_events.tobytes()).hexdigest())))
"""


def _child(before_init="SEEN = None", **env):
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, before_init],
        env={**os.environ, "NINEPOOL_ARCH": "cpu", **env},
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_workers_that_run_a_launch_are_pinned_each_to_cpus_of_its_own():
    got = _child(NINEPOOL_THREADS="2")
    pinned = {int(t): c for t, c in got["pinned"].items()}
    assert len(pinned) == 2
    assert got["main"] not in pinned
    # The threads pinned are exactly those that ran the 2,048-shot launch.
    assert sorted(pinned) == got["ran"]
    a, b = pinned.values()
    assert not set(a) & set(b) and sorted(a + b) == got["cpus"]  # apart, and every CPU used
    for t, cpus in pinned.items():
        assert got["affinity"][str(t)] == cpus
    # Nothing else is pinned: the main thread keeps every CPU.
    assert got["affinity"][str(got["main"])] == got["cpus"]

    off = _child(NINEPOOL_THREADS="2", NINEPOOL_PIN_THREADS="0")
    assert off["pinned"] == {}
    assert all(a == off["cpus"] for a in off["affinity"].values())
    assert len(off["ran"]) == 2
    assert off["digest"] == got["digest"]  # the same results to the bit

    one = _child(NINEPOOL_THREADS="1")
    assert one["pinned"] == {}
    assert one["digest"] == got["digest"]


def test_more_workers_than_cpus_go_round_them():
    cpus = len(os.sched_getaffinity(0))
    got = _child(NINEPOOL_THREADS=str(cpus + 1))
    pinned = {int(t): c for t, c in got["pinned"].items()}
    assert len(pinned) == cpus + 1
    assert all(len(c) == 1 for c in pinned.values())
    counts = {c: [g[0] for g in pinned.values()].count(c) for c in got["cpus"]}
    assert sorted(counts.values()) == [1] * (cpus - 1) + [2]


def test_cpu_groups_are_disjoint_and_cover_the_cpus():
    from ninepool_ti.physics.pinning import cpu_groups

    assert cpu_groups([0, 1], 2) == [(0,), (1,)]
    # Two workers on 16 CPUs: the even and the odd ones, not CPUs 0 and 1 only (other
    # processes' workers spread over all of them).
    assert cpu_groups(list(range(16)), 2) == [tuple(range(0, 16, 2)), tuple(range(1, 16, 2))]
    assert cpu_groups([2, 5, 7], 2) == [(2, 7), (5,)]
    assert cpu_groups([0, 1], 3) == [(0,), (1,), (0,)]


# Where no thread's CPU time can be read, one calibration launch is enough to give up.
_NO_TIMES = """
SEEN = []
real_busy = pinning._busy
def _busy(buf, reps):
    SEEN.append(reps)
    return real_busy(buf, reps)
pinning._busy = _busy
pinning._cpu_ns = lambda tids: {}
"""


def test_nothing_is_pinned_where_the_workers_cannot_be_told_apart():
    blind = _child(_NO_TIMES, NINEPOOL_THREADS="2")
    assert blind["pinned"] == {}
    assert blind["seen"] == [1, 2000]  # the compiling launch and one calibration launch


# The second worker's affinity refused: the first is given its CPUs back.
_REFUSED = """
SEEN = []
real_set = os.sched_setaffinity
def refusing(tid, cpus):
    SEEN.append(tid)
    if len(SEEN) == 2:
        raise PermissionError("refused")
    real_set(tid, cpus)
os.sched_setaffinity = refusing
"""


def test_pinning_is_all_or_nothing():
    got = _child(_REFUSED, NINEPOOL_THREADS="2")
    assert got["pinned"] == {}
    first = got["seen"][0]
    assert got["seen"][2] == first  # given back
    assert all(a == got["cpus"] for a in got["affinity"].values())


class _Fake:
    """Threads 11-14 started since init; ``busy`` says which of them run in each launch."""

    def __init__(self, monkeypatch, busy):
        from ninepool_ti.physics import pinning

        self.busy, self.launches, self.ns = list(busy), [], {t: 0 for t in (11, 12, 13, 14)}
        monkeypatch.setattr(pinning, "threads_now", lambda: {1, 2, 11, 12, 13, 14})
        monkeypatch.setattr(pinning, "_cpu_ns", lambda tids: {t: self.ns[t] for t in tids})
        monkeypatch.setattr(pinning, "_busy", self.launch)
        self.find = lambda: pinning.find_workers({1, 2}, threads=2, cpus=2, task_items=512)

    def launch(self, buf, reps):
        self.launches.append(reps)
        if reps > 1:  # the compiling launch is not counted
            for t, d in self.busy.pop(0).items():
                self.ns[t] += d


def test_the_workers_are_the_threads_that_ran_and_only_they(monkeypatch):
    # Exactly two threads ran: those, busiest first.
    f = _Fake(monkeypatch, [{12: 5, 14: 9}])
    assert f.find() == [14, 12] and f.launches == [1, 2000]
    # Another thread busy too, in every launch: never a guess among the three.
    f = _Fake(monkeypatch, [{11: 50, 12: 5, 14: 9}] * 4)
    assert f.find() == [] and f.launches == [1, 2000, 2000, 2000, 2000]
    # ... busy in the first launch only: the second launch tells the workers.
    f = _Fake(monkeypatch, [{11: 50, 12: 5, 14: 9}, {12: 5, 14: 9}])
    assert f.find() == [14, 12]
    # One worker not yet scheduled: a longer launch finds both.
    f = _Fake(monkeypatch, [{12: 5}, {12: 5, 14: 9}])
    assert f.find() == [14, 12] and f.launches == [1, 2000, 8000]
    # No thread's time grows: give up at once.
    f = _Fake(monkeypatch, [{}])
    assert f.find() == [] and f.launches == [1, 2000]
