"""Keep Taichi's CPU worker threads apart: each on CPUs of its own (Linux).

Taichi's CPU thread pool sleeps between launches and is woken for each one. Linux places a
waking thread on or near the CPU that woke it, so after a spell of serial work both workers of
a 2-core machine were found stacked on one CPU, and they stayed there as long as launches were
short (a few ms): the load balancer never got round to moving one. A batch of 64 shots then ran
on one core at half the rate it runs at when the two workers are apart, or at full rate, from
one run to the next (docs/physics.md, "Small batches: the workers pinned"). Giving each worker
its own CPUs (``cpu_groups``: one each on a 2-core machine) keeps them apart.

The workers are found by what they do: threads started since ``ti.init`` that run while a
short parallel kernel does (``/proc/self/task/*/schedstat``). Nothing is pinned where that
cannot be read (it gives up after one launch), where fewer or more threads than Taichi's
thread count are seen in four launches (another thread busy throughout, say), where an
affinity cannot be set, with one thread, off the CPU, or with ``NINEPOOL_PIN_THREADS=0``
(``runtime.init`` reads it); ``runtime.current()["pinned"]`` is then empty and small batches
run serialised up to 12 items (``runtime.serial_max``). Results do not depend on it: which
thread runs a shot never changes a bit of it.
"""

import contextlib
import os
import threading

import numpy as np
import taichi as ti


def threads_now() -> set[int]:
    """The thread ids of this process (empty where /proc cannot be read)."""
    try:
        return {int(t) for t in os.listdir("/proc/self/task")}
    except OSError:
        return set()


def _cpu_ns(tids) -> dict[int, int]:
    out = {}
    for t in tids:
        try:
            with open(f"/proc/self/task/{t}/schedstat") as f:
                out[t] = int(f.read().split()[0])
        except (OSError, ValueError, IndexError):
            pass
    return out


@ti.kernel
def _busy(out: ti.types.ndarray(), reps: ti.i32):
    for i in range(out.shape[0]):
        x = 0.0
        for _ in range(reps):
            x = x * 0.999 + 1.0
        out[i] = x


def find_workers(
    before: set[int], threads: int, cpus: int, task_items: int, tries: int = 4
) -> list[int]:
    """Ids of the ``threads`` threads, started since ``before`` (the threads before
    ``ti.init``), that run a parallel launch, busiest first, or [] if they cannot all be
    seen. ``cpus``: how many CPUs the process may use; ``task_items``: iterations per task of
    Taichi's CPU range-for (runtime.TASK_ITEMS)."""
    # Eight tasks for each worker that can run at once: every worker is woken for a launch
    # (and so runs) whether or not it gets a task.
    buf = np.zeros(task_items * 8 * max(1, min(threads, cpus)))
    reps = 2000
    _busy(buf, 1)  # compiles it; Taichi may start its pool at the first launch
    cand = sorted(threads_now() - before - {threading.get_native_id()})
    if len(cand) < threads:
        return []
    for _ in range(tries):
        start = _cpu_ns(cand)
        _busy(buf, reps)
        end = _cpu_ns(cand)
        ran = sorted((end[t] - start[t], t) for t in start if t in end)
        ran = [t for d, t in reversed(ran) if d > 0]
        if not ran:
            return []  # no thread's CPU time is seen to grow: nothing to go by here
        if len(ran) == threads:
            return ran
        if len(ran) < threads:
            reps *= 4  # a worker not yet scheduled when the launch ended: a longer launch
        # More threads than Taichi's workers ran (another thread was busy): try again.
    return []


def cpu_groups(cpus: list[int], threads: int) -> list[tuple[int, ...]]:
    """Disjoint sets of ``cpus`` for ``threads`` workers: every ``threads``-th CPU from the
    k-th for worker k while there are CPUs enough (on 2 CPUs, one each; on 16 with 2 workers,
    the even and the odd ones, so that other processes' workers still spread over all of
    them), else one CPU each, round the CPUs."""
    if threads <= len(cpus):
        return [tuple(cpus[k::threads]) for k in range(threads)]
    return [(cpus[k % len(cpus)],) for k in range(threads)]


def pin_workers(before: set[int], threads: int, task_items: int) -> dict[int, tuple]:
    """Pin Taichi's ``threads`` CPU workers (threads started since ``before``, the threads
    before ``ti.init``) each to its own group of this process's CPUs (``cpu_groups``); returns
    {thread id: CPUs}, empty where nothing was pinned."""
    if threads < 2 or not hasattr(os, "sched_setaffinity"):
        return {}
    try:
        cpus = sorted(os.sched_getaffinity(0))
    except OSError:
        return {}
    if len(cpus) < 2:
        return {}
    workers = find_workers(before, threads, len(cpus), task_items)
    pinned = {}
    for t, group in zip(workers, cpu_groups(cpus, threads)):
        try:
            os.sched_setaffinity(t, set(group))
        except OSError:  # all or nothing: give back the CPUs of those already pinned
            for u in pinned:
                with contextlib.suppress(OSError):
                    os.sched_setaffinity(u, set(cpus))
            return {}
        pinned[t] = group
    return pinned
