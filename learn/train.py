"""``ninepool train``: self-play and updates in turn, on this machine or on Ray (``run`` holds
the run's state and the loop both backends share)."""

from __future__ import annotations

import os
import shutil

from learn import config as C
from learn.async_learner import AsyncUpdates
from learn.ray_backend import train_ray
from learn.run import Run, finish, loop
from learn.selfplay import SelfPlay


def train(
    cfg: C.TrainConfig,
    run_dir: str,
    resume: bool = False,
    progress: bool = True,
    final_eval: bool = True,
    on_iteration=None,
) -> dict:
    """Run training; returns the final summary (also written to ``summary.json``).

    ``on_iteration(ctx, row)`` is called after each iteration, with ``ctx`` the ``Run``
    (local backend) or the ``ray_backend.RayTrainer`` (ray backend)."""
    if cfg.train.backend == "ray":
        return train_ray(cfg, run_dir, resume, progress, final_eval, on_iteration)
    run = Run(cfg, run_dir, resume, refuse_done=True)
    sp = SelfPlay(cfg, run.net)
    if cfg.train.async_updates:
        run.updates = AsyncUpdates(run)
    try:
        loop(cfg, run.iteration, lambda: run.step(sp), progress, on_iteration, run)
        if run.updates is not None:
            run.updates.final()
            run.closing_row()  # the steps that state brought, in metrics.jsonl too
            # The learner's last state is newer than any checkpoint on disk: finish writes it.
            run.saved = None
    finally:
        if run.updates is not None:
            run.updates.close()
        sp.close()
    return finish(run, final_eval, {"backend": "local"})


def fresh_dir(path: str):
    if os.path.exists(path):
        shutil.rmtree(path)
