"""Adam steps beside self-play (``train.async_updates``): the learner in a spawned process.

In the synchronous loop (the paper's, and the key's default; ``cpu.yaml`` turns it on)
self-play waits while the learner takes ``train.updates_per_iteration`` steps after each
iteration's games. Here a spawned process holds a copy of the learner and the replay and
steps whenever it has data, while the training process plays; self-play takes the learner's
latest state at the start of each iteration, so the weights it plays with are at most about
one iteration old.

- **At most as many updates as the synchronous loop**: the process earns
  ``updates_per_iteration`` steps for each iteration whose tuples reach it once the replay
  holds ``warmup_tuples``, and never steps beyond them. A learner that keeps up (a GPU)
  takes the synchronous loop's updates a game; a slower one (a CPU whose cores self-play
  keeps busy) takes what the spare CPU allows.
- **Out of self-play's way**: ``train.learner_threads`` torch threads (1) at the idle CPU
  priority (``train.learner_priority``), so on a CPU it uses the cycles self-play leaves
  idle: self-play's Python runs on one core between its parallel kernels (about 1.35 of 2
  cores busy on this machine).
- **Nothing waits on a pipe**: tuples go to the process through a ``multiprocessing.Queue``
  (its feeder thread writes them), a reader thread inside the process takes them as they
  arrive and the loop adds them between steps; a snapshot comes back only when asked for,
  and the training process picks it up without blocking at its next iteration.
- **Checkpoints** are the synchronous loop's files: the training process keeps its own copy of
  the replay (the same tuples, added in the same order) and writes the checkpoint with the
  learner state, sampling RNG and step count of the latest snapshot. Steps taken after that
  snapshot are lost if the run is killed; ``--resume`` restarts the process from the file.
- **Not reproducible step for step**: how many steps fall between two iterations depends on
  the machine's timing, so two runs of the same seed differ (the games of one iteration are
  still a function of the seed, the game id and the weights).
"""

from __future__ import annotations

import io
import multiprocessing as mp
import os
import queue
import threading
import time
import traceback

import numpy as np
import torch

from learn import config as C
from learn.learner import Learner
from learn.nets import build_net
from learn.replay_buffer import ReplayBuffer
from ninepool_ti import NinepoolError

#: How long ``final`` waits for the learner's last snapshot before giving up.
FINAL_TIMEOUT_S = 120.0


class LearnerProcessError(RuntimeError):
    """The learner process raised: its exception and traceback (a bug, not a user's)."""


class LearnerProcessExited(NinepoolError):
    """The learner process is gone without a word (killed, out of memory): one line."""


def _pack(obj) -> bytes:
    """``obj`` (tensors on any device) as ``torch.save`` bytes on the CPU: plain bytes cross
    a queue as they are, where a tensor would go through torch's shared-memory reductions
    and a CUDA tensor not at all."""
    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


def _unpack(data: bytes):
    return torch.load(io.BytesIO(data), map_location="cpu", weights_only=False)


def _idle_priority() -> None:
    """This process (and the threads it starts) on the cycles nothing else wants: Linux's
    ``SCHED_IDLE`` where the platform has it, else the lowest ``nice``."""
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):
        try:
            os.nice(19)
        except (AttributeError, OSError):
            pass


def _serve(cfg_dict: dict, init: bytes, inbox, outbox) -> None:
    """The learner process: take tuples, step, answer snapshot requests, until "stop"."""
    try:
        _run_learner(cfg_dict, _unpack(init), inbox, outbox)
    except BaseException as e:  # every failure goes back as one message, then the exit
        tb = traceback.format_exc(limit=6)
        outbox.put(("error", f"{type(e).__name__}: {e}", tb))


def _run_learner(cfg_dict: dict, init: dict, inbox, outbox) -> None:
    cfg = C.from_dict(cfg_dict, "the run's config")
    tc = cfg.train
    if tc.learner_priority == "idle":
        _idle_priority()
    torch.set_num_threads(tc.learner_threads)
    learner = Learner(build_net(cfg.net), cfg.learner, device=init["device"])
    learner.load_state_dict(init["learner"])
    replay = ReplayBuffer(tc.replay_capacity)
    replay.load_state_dict(init["replay"])
    rng = np.random.default_rng()
    rng.bit_generator.state = init["rng"]
    torch.set_rng_state(init["torch_rng"])

    # A reader thread takes every message off the queue as it arrives, so the training
    # process never waits for a step to end; the loop below drains it between steps.
    pending: queue.SimpleQueue = queue.SimpleQueue()

    def read():
        while True:
            msg = inbox.get()
            pending.put(msg)
            if msg[0] == "stop":
                return

    threading.Thread(target=read, daemon=True).start()
    budget = 0  # steps earned and not taken yet
    losses = []  # since the last snapshot
    while True:
        msgs = []
        try:
            # Block while there is nothing to do; otherwise take what has arrived.
            msgs.append(pending.get(block=budget == 0))
            while True:
                msgs.append(pending.get_nowait())
        except queue.Empty:
            pass
        for msg in msgs:
            kind = msg[0]
            if kind == "add":
                replay.add_batch(msg[1])
                if len(replay) >= tc.warmup_tuples:
                    budget += tc.updates_per_iteration
            elif kind == "snapshot":
                outbox.put(
                    (
                        "snapshot",
                        _pack(
                            {
                                "learner": learner.state_dict(),
                                "rng": rng.bit_generator.state,
                                "torch_rng": torch.get_rng_state(),
                                "losses": losses,
                            }
                        ),
                    )
                )
                losses = []
            elif kind == "stop":
                outbox.cancel_join_thread()  # nothing more will be read: exit at once
                return
        if budget > 0 and len(replay):
            losses.append(learner.step(replay.sample(cfg.learner.batch, rng)))
            budget -= 1


class AsyncUpdates:
    """The training process's side of the learner process of a ``Run``."""

    def __init__(self, run):
        self.run = run
        ctx = mp.get_context("spawn")  # Taichi and torch threads do not survive a fork
        self.inbox = ctx.Queue()
        self.outbox = ctx.Queue()
        init = {
            "device": str(run.learner.device),
            "learner": run.learner.state_dict(),
            "replay": run.replay.state_dict(),
            "rng": run.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
        }
        self.proc = ctx.Process(
            target=_serve,
            args=(run.cfg.to_dict(), _pack(init), self.inbox, self.outbox),
            daemon=True,
            name="ninepool-learner",
        )
        self.proc.start()
        # One snapshot request is always outstanding: this one, then each applied snapshot
        # asks for the next (``refresh``).
        self.inbox.put(("snapshot",))
        self.losses = []  # the losses of the steps of the snapshot applied last

    def add(self, arrays: dict) -> None:
        """Send one iteration's tuples (field arrays, as ``ReplayBuffer.add_batch`` takes)."""
        self._check()
        self.inbox.put(("add", arrays))

    def refresh(
        self, wait: bool = False, ask_next: bool = True, timeout: float = FINAL_TIMEOUT_S
    ) -> bool:
        """Apply the snapshot that has come back, if any (``wait``: wait for one), and ask
        for the next (``ask_next``); True if one was applied. The run's learner, net and
        sampling RNG then hold the learner process's state of that moment."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                msg = self.outbox.get(timeout=0.2) if wait else self.outbox.get_nowait()
                break
            except queue.Empty:
                self._check()
                if not wait:
                    return False
                if time.monotonic() > deadline:
                    raise LearnerProcessExited(
                        f"the learner process sent no state in {timeout:.0f} s"
                    ) from None
        self._raise_if_error(msg)
        snap = _unpack(msg[1])
        if ask_next:  # the next one, to be back by the next iteration
            self.inbox.put(("snapshot",))
        run = self.run
        run.learner.load_state_dict(snap["learner"])
        run.rng.bit_generator.state = snap["rng"]
        torch.set_rng_state(snap["torch_rng"])
        self.losses = snap["losses"]
        return True

    def take_losses(self) -> list:
        """The losses of the steps the last applied snapshot brought (once: then [])."""
        out, self.losses = self.losses, []
        return out

    def final(self) -> None:
        """The learner's state as it stops (applied to the run), then the process's end: the
        snapshot asked for last is taken and one more asked for, which the process answers
        once it has taken in every tuple sent before it."""
        try:
            self.refresh(wait=True)
            brought = self.losses  # each refresh replaces them: keep both snapshots' steps
            self.refresh(wait=True, ask_next=False)
            self.losses = brought + self.losses
        finally:
            self.close()

    def close(self) -> None:
        if self.proc.is_alive():
            try:
                self.inbox.put(("stop",))
            except (OSError, ValueError):
                pass
            self.proc.join(timeout=10)
            if self.proc.is_alive():
                self.proc.terminate()
                self.proc.join(timeout=5)
        for q in (self.inbox, self.outbox):
            q.cancel_join_thread()
            q.close()

    def _raise_if_error(self, msg) -> None:
        if msg[0] == "error":
            raise LearnerProcessError(f"the learner process failed: {msg[1]}\n{msg[2]}")

    def _check(self) -> None:
        if not self.proc.is_alive():
            try:
                msg = self.outbox.get(timeout=1.0)
            except queue.Empty:
                msg = None
            if msg is not None:
                self._raise_if_error(msg)
            raise LearnerProcessExited(
                f"the learner process exited (exit code {self.proc.exitcode}); "
                "--resume goes on from the last checkpoint"
            )
