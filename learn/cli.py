"""``ninepool train``, added to the ``ninepool`` command line through the
``ninepool.commands`` entry point."""

from __future__ import annotations

import errno
import math
import os
import shutil
import time

from learn import config as C
from learn.run import read_saved
from learn.train import fresh_dir, train
from ninepool_ti import ConfigError, NinepoolError
from ninepool_ti.cli import command


def add_train(sub) -> None:
    t = command(
        sub,
        "train",
        "train the agent: self-play with the planner and the current nets, replay, Adam "
        "updates, checkpoints, metrics and plots in a run directory",
        cmd_train,
    )
    t.add_argument(
        "--config",
        help="a YAML config file, or the name of a shipped one: "
        + ", ".join(C.shipped())
        + " (default: cpu; with --resume: the run's own config.yaml)",
    )
    t.add_argument("--run-dir", help="run directory (default runs/NAME__SEED__TIME)")
    t.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --run-dir; only "
        + ", ".join(C.RESUMABLE)
        + " may change (each change is recorded in config.yaml and metrics.jsonl)",
    )
    t.add_argument(
        "--set",
        action="append",
        metavar="SECTION.KEY=VALUE",
        help="override a config value, e.g. --set selfplay.noise=fastfiz, or the run's name with "
        "--set name=NAME (repeatable)",
    )
    t.add_argument(
        "--fresh",
        action="store_true",
        help="delete --run-dir first (only a run's directory: one with config.yaml, ckpt.pt "
        "or metrics.jsonl, or an empty one)",
    )
    t.add_argument(
        "--time-budget",
        type=float,
        help="stop training after this many seconds (0: no limit); checked after each "
        "iteration, so the last iteration and the final evaluation come on top",
    )
    t.add_argument("--iterations", type=int, help="override train.iterations")
    t.add_argument("--no-eval", action="store_true", help="skip the final evaluation")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.add_argument(
        "--backend",
        choices=["local", "ray"],
        help="where self-play runs: local spawned processes (default) or Ray actors "
        "(pip install 'ninepool[ray]'); same seed and worker count, same run",
    )
    t.add_argument(
        "--address",
        help="ray only: cluster to join ('auto' = the one `ray start` made here; "
        "'ray://HOST:10001'); default: start a local Ray instance",
    )
    t.add_argument(
        "--workers",
        type=int,
        help="self-play workers (override selfplay.workers; local 0 = in-process, "
        "ray 0 = one per cluster CPU)",
    )


def cmd_train(args) -> int:
    _check_options(args)
    if args.resume:
        if not args.run_dir:
            raise ConfigError("--resume needs --run-dir runs/NAME")
        saved = read_saved(args.run_dir)  # checked before anything else runs
        saved_cfg = C.from_dict(saved["extra"]["config"], os.path.join(args.run_dir, "ckpt.pt"))
        cfg = _resume_config(args, saved_cfg)
    else:
        cfg = C.load(C.find(args.config or "cpu"), args.set or ())
    _apply_options(cfg, args)
    run_dir = args.run_dir or os.path.join(
        "runs", f"{cfg.name}__{cfg.train.seed}__{time.strftime('%Y%m%d-%H%M%S')}"
    )
    if args.resume:
        C.resume_changes(saved_cfg, cfg)  # a key that may not change: refused now
        if not os.access(run_dir, os.W_OK):
            raise ConfigError(f"--resume: cannot write in {run_dir}")
    elif os.path.exists(os.path.join(run_dir, "ckpt.pt")) and not args.fresh:
        raise ConfigError(
            f"{run_dir} holds a run: pass --resume to continue or --fresh to start over"
        )
    elif os.path.exists(run_dir) and not os.path.isdir(run_dir):
        raise ConfigError(f"--run-dir {run_dir} is a file, not a directory")
    foreign = os.path.isdir(run_dir) and os.listdir(run_dir) and not _is_run(run_dir)
    if args.fresh and foreign:
        raise ConfigError(
            f"--fresh deletes a run directory; {run_dir} holds files but no run "
            "(no config.yaml, ckpt.pt or metrics.jsonl): not deleted"
        )
    if not args.resume and foreign:  # a run there would mix its files with them
        raise ConfigError(
            f"{run_dir} holds files but no run: a new run needs a new or empty folder "
            "(choose another --run-dir)"
        )
    made = not args.resume and (args.fresh or not os.path.exists(run_dir))
    if args.fresh:
        fresh_dir(run_dir)
    if not args.resume:
        try:
            os.makedirs(run_dir, exist_ok=True)
        except OSError as e:
            raise ConfigError(f"cannot make --run-dir {run_dir}: {e.strerror}") from None
    try:
        summary = train(
            cfg, run_dir, resume=args.resume, progress=not args.quiet, final_eval=not args.no_eval
        )
    except (NinepoolError, OSError) as e:
        if made and not os.path.exists(os.path.join(run_dir, "ckpt.pt")):
            shutil.rmtree(run_dir, ignore_errors=True)  # nothing of a run was made
        if isinstance(e, OSError) and e.errno in _DISK_ERRORS:
            raise ConfigError(f"cannot write {e.filename or run_dir}: {e.strerror}") from None
        raise
    ev = summary.get("eval")
    counts = ("iterations", "games", "tuples", "updates")
    msg = ", ".join(_count(summary[k], k) for k in counts) + f" in {summary['wall_s']:.0f} s"
    if ev:
        lo, hi = ev["run_out_ci95"]
        msg += (
            f"; held-out run-out {ev['run_out_rate']:.1%} [{lo:.1%}, {hi:.1%}] over "
            f"{ev['games']} games"
        )
    print(f"{msg}; run in {run_dir}")
    return 0


def _count(n: int, noun: str) -> str:
    """ "1 iteration", "2 iterations" (``noun`` plural)."""
    return f"{n} {noun[:-1] if n == 1 else noun}"


RUN_MARKS = ("config.yaml", "ckpt.pt", "metrics.jsonl")  # files only a run's folder holds


def _is_run(path: str) -> bool:
    """Whether ``path`` holds a training run (what ``--fresh`` may delete)."""
    return any(os.path.exists(os.path.join(path, f)) for f in RUN_MARKS)


# A full, read-only or forbidden disk: the user's to fix, said in one line.
_DISK_ERRORS = (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EFBIG)


def _check_options(args) -> None:
    """The options that need no config, checked before anything is read or run."""
    if args.iterations is not None and args.iterations < 1:
        raise ConfigError(f"--iterations must be 1 or more, not {args.iterations}")
    if args.time_budget is not None and not (
        math.isfinite(args.time_budget) and args.time_budget >= 0
    ):
        raise ConfigError(f"--time-budget must be 0 (none) or more seconds, not {args.time_budget}")
    if args.workers is not None and args.workers < 0:
        raise ConfigError(f"--workers must be 0 or more, not {args.workers}")
    if args.resume and args.fresh:
        raise ConfigError("--resume continues the run in --run-dir, --fresh deletes it: pick one")


def _resume_config(args, saved: C.TrainConfig) -> C.TrainConfig:
    """The config a resumed run asks for: --config if given, else the run's config.yaml (the
    checkpoint's config where the file is gone), with --set applied."""
    if args.config:
        return C.load(C.find(args.config), args.set or ())
    path = os.path.join(args.run_dir, "config.yaml")
    if os.path.exists(path):
        return C.load(path, args.set or ())
    return C.from_dict(C.apply_overrides(saved.to_dict(), args.set or ()), "--resume")


def _apply_options(cfg, args):
    """--iterations, --time-budget, --backend, --address and --workers over the config's
    train.iterations, train.time_budget_s, train.backend, train.address and
    selfplay.workers."""
    if args.iterations is not None:
        cfg.train.iterations = args.iterations
    if args.time_budget is not None:
        cfg.train.time_budget_s = args.time_budget
    if args.backend:
        cfg.train.backend = args.backend
    if args.address is not None:
        if cfg.train.backend != "ray":
            raise ConfigError("--address is for --backend ray")
        cfg.train.address = args.address
    if args.workers is not None:
        cfg.selfplay.workers = args.workers
