"""``ninepool train``, added to the ``ninepool`` command line through the
``ninepool.commands`` entry point."""

from __future__ import annotations

import os
import time

from learn import config as C
from learn.train import fresh_dir, train
from ninepool_ti import ConfigError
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
        default="configs/cpu.yaml",
        help="YAML config (configs/paper.yaml, cpu.yaml, smoke.yaml)",
    )
    t.add_argument("--run-dir", help="run directory (default runs/NAME__SEED__TIME)")
    t.add_argument("--resume", action="store_true", help="continue the run in --run-dir")
    t.add_argument(
        "--set",
        action="append",
        metavar="SECTION.KEY=VALUE",
        help="override a config value, e.g. --set selfplay.noise=fastfiz (repeatable)",
    )
    t.add_argument("--fresh", action="store_true", help="delete --run-dir first")
    t.add_argument("--time-budget", type=float, help="stop after this many seconds")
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
    cfg = C.load(args.config, args.set or ())
    if args.time_budget is not None:
        cfg.train.time_budget_s = args.time_budget
    if args.iterations is not None:
        cfg.train.iterations = args.iterations
    _apply_backend(cfg, args)
    run_dir = args.run_dir or os.path.join(
        "runs", f"{cfg.name}__{cfg.train.seed}__{time.strftime('%Y%m%d-%H%M%S')}"
    )
    if args.resume:
        if not args.run_dir:
            raise ConfigError("--resume needs --run-dir runs/NAME")
        if "--config" not in args.argv:
            cfg = C.load(os.path.join(run_dir, "config.yaml"), args.set or ())
            _apply_backend(cfg, args)
    elif os.path.exists(os.path.join(run_dir, "ckpt.pt")) and not args.fresh:
        raise ConfigError(
            f"{run_dir} holds a run: pass --resume to continue or --fresh to start over"
        )
    elif args.fresh:
        fresh_dir(run_dir)
    summary = train(
        cfg, run_dir, resume=args.resume, progress=not args.quiet, final_eval=not args.no_eval
    )
    ev = summary.get("eval")
    msg = (
        f"{summary['iterations']} iterations, {summary['games']} games, "
        f"{summary['tuples']} tuples, {summary['updates']} updates in {summary['wall_s']:.0f} s"
    )
    if ev:
        lo, hi = ev["run_out_ci95"]
        msg += (
            f"; held-out run-out {ev['run_out_rate']:.1%} [{lo:.1%}, {hi:.1%}] over "
            f"{ev['games']} games"
        )
    print(f"{msg}; run in {run_dir}")
    return 0


def _apply_backend(cfg, args):
    """--backend / --address / --workers over the config's train.backend, train.address and
    selfplay.workers."""
    if args.backend:
        cfg.train.backend = args.backend
    if args.address is not None:
        if cfg.train.backend != "ray":
            raise ConfigError("--address is for --backend ray")
        cfg.train.address = args.address
    if args.workers is not None:
        if args.workers < 0:
            raise ConfigError(f"--workers must be 0 or more, not {args.workers}")
        cfg.selfplay.workers = args.workers
