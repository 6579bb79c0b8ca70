"""``ninepool``: the command line. Every user mistake is one line on stderr and exit status 2."""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

import numpy as np

from .errors import ConfigError, InputError, NinepoolError

UNITS = """conventions (the same as pooltool's):
  SI units. Table frame: origin at the corner of the playing surface at the cushion noses,
  x across the table (0..w), y along it (0..l); 9-ft: w = 1.27 m, l = 2.54 m; 7-ft: 0.9906 x 1.9812.
  Head string y = l/4 (break from behind it); foot spot (w/2, 3l/4).
  Ball ids: cue, 1..9. Pockets: lb (0,0) rb (w,0) lc (0,l/2) rc (w,l/2) lt (0,l) rt (w,l).
  A shot: V0 cue-stick speed (m/s, 0 < V0 <= 10); phi aim in degrees counter-clockwise from +x;
  theta cue elevation in degrees [0, 90); a, b tip offsets as fractions of R (a = +1 the left
  edge seen from behind the cue, b = +1 the top); a^2 + b^2 <= 0.36 (beyond is a miscue)."""


def _write_json_atomic(path: str, obj) -> None:
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(obj, f, indent=1)
    os.replace(tmp, path)


def _set_arch(args):
    if getattr(args, "arch", None):
        os.environ["NINEPOOL_ARCH"] = args.arch


def cmd_simulate(args) -> int:
    from .shotio import load_shots
    from .shots import simulate_shots
    from .table import BALL_IDS, make_table
    from .trajectory import paths

    batch = load_shots(args.input, args.table)
    table = make_table(batch.table)
    _set_arch(args)
    res = simulate_shots(
        batch.balls,
        batch.on_table,
        batch.actions,
        table=table,
        trace=args.trace,
        ids=batch.ids,
        noise=_noise(batch.noise),
        seed=batch.seed,
    )
    verdicts = _judge(batch, res) if args.rules else None
    out = []
    for k, sid in enumerate(batch.ids):
        r = {"id": sid, **res.summary(k)}
        if verdicts is not None:
            r["verdict"] = verdicts[k].to_dict()
        if batch.noise not in (None, "none"):
            names = ("V0", "phi", "theta", "a", "b")
            r["action_played"] = {f: round(float(v), 6) for f, v in zip(names, res.actions[k])}
        if res.truncated[k]:
            r["truncated"] = True
        if args.trace:
            ps = paths(res.trace, k, res.params, step=args.trace_step)
            r["trace"] = {
                BALL_IDS[b]: [[round(float(x), 5), round(float(y), 5)] for x, y in p]
                for b, p in enumerate(ps)
                if len(p) and batch.on_table[k, b]
            }
        out.append(r)
    _write_json_atomic(args.output, {"table": table.name, "results": out})
    print(f"simulated {len(out)} shot(s) -> {args.output}")
    return 0


def _noise(name):
    if name in (None, "none"):
        return None
    from .noise import get_noise

    try:
        return get_noise(name)
    except NinepoolError as e:
        raise InputError(str(e), field="noise") from None


def _judge(batch, res):
    from . import rules

    ctxs = []
    for sid, shot in zip(batch.ids, batch.raw):
        c = shot.get("context", {}) or {}
        if not isinstance(c, dict):
            raise InputError("must be an object", sid, "context")
        bad = set(c) - {"break", "push_out", "fouls_in_a_row"}
        if bad:
            raise InputError(f"unknown key(s) {sorted(bad)}", sid, "context")
        try:
            ctxs.append(
                rules.ShotContext(
                    is_break=bool(c.get("break", False)),
                    push_out=bool(c.get("push_out", False)),
                    push_out_allowed=bool(c.get("push_out", False)),
                    fouls_in_a_row=int(c.get("fouls_in_a_row", 0)),
                )
            )
        except InputError as e:
            raise InputError(str(e), sid, "context") from None
    if not batch.on_table[:, 1:].any(1).all():
        k = int(np.argmin(batch.on_table[:, 1:].any(1)))
        raise InputError(
            "--rules nine-ball needs an object ball on the table", batch.ids[k], "balls"
        )
    return rules.judge_batch(res, batch.on_table, ctxs)


def _import_rl(name):
    """``--agent rl`` lives in learn/ (torch): the CLI may reach up into it, lazily."""
    if name == "rl":
        try:
            import learn.agent  # noqa: F401
        except ImportError as e:
            raise ConfigError(f"the rl agent needs torch and the learn package: {e}") from None


def _make_agent(args):
    """The agent of ``--agent`` (a name or ``name:key=value,...``), with ``--noise`` for the
    planners and ``--checkpoint`` for rl unless the spec sets them."""
    from .agents import make_agent, parse_spec

    _import_rl(parse_spec(args.agent)[0])
    kw = {"checkpoint": args.checkpoint} if args.checkpoint else {}
    return make_agent(args.agent, noise=args.noise, **kw)


def cmd_eval(args) -> int:
    from .evaluate import evaluate, plot_hist
    from .table import make_table

    _set_arch(args)
    agent = _make_agent(args)
    summary = evaluate(
        agent,
        games=args.games,
        seed=args.seed,
        noise=args.noise,
        table=make_table(args.table),
        progress=not args.quiet,
        agent_name=args.agent,
    )
    if args.json:
        _write_json_atomic(args.json, summary)
    png = args.png or (os.path.splitext(args.json)[0] + ".png" if args.json else None)
    if png:
        plot_hist([summary], png)
    lo, hi = summary["run_out_ci95"]
    print(
        f"{args.agent} ({args.noise}): run-out {summary['run_out_rate']:.1%} "
        f"[{lo:.1%}, {hi:.1%}] over {args.games} games; hist {summary['consecutive_hist']}; "
        f"{summary['mean_decision_s'] * 1e3:.0f} ms/decision"
        + (f"; wrote {args.json}" if args.json else "")
        + (f", {png}" if png else "")
    )
    return 0


def cmd_play(args) -> int:
    from .evaluate import play_run
    from .replay import game_picture, render_game
    from .table import make_table

    if os.path.splitext(args.output)[1].lower() not in (".gif", ".mp4"):
        raise InputError(f"--output must end in .gif or .mp4, not {args.output!r}")
    _set_arch(args)
    table = make_table(args.table)
    agent = _make_agent(args)
    r = play_run(agent, 0, args.seed, args.noise, table, keep=True)
    render_game(r.records, table, args.output, mode=args.mode, fps=args.fps)
    png = os.path.splitext(args.output)[0] + ".png"
    game_picture(r.records, table, png)
    what = "ran out" if r.run_out else f"pocketed {r.pocketed} then missed"
    print(f"{args.agent}: {what} in {r.shots} shot(s); wrote {args.output} and {png}")
    return 0


def cmd_features(args) -> int:
    from .aiming import macros
    from .features import feature_sheet
    from .shotio import parse_shots
    from .table import make_table

    try:
        with open(args.state) as f:
            doc = json.load(f)
    except FileNotFoundError:
        raise InputError(f"no such file: {args.state}") from None
    except json.JSONDecodeError as e:
        raise InputError(f"{args.state} is not valid JSON: {e.msg} at line {e.lineno}") from None
    if not isinstance(doc, dict) or "balls" not in doc:
        raise InputError('the state must be {"balls": {"cue": [x, y], ...}}', field="balls")
    shot = {"id": "state", "balls": doc["balls"], "action": {"V0": 1.0, "phi": 0.0}}
    batch = parse_shots({"table": doc.get("table", "9ft"), "shots": [shot]})
    table = make_table(batch.table)
    from .params import DEFAULT
    from .shots import validate

    validate(batch.balls, batch.on_table, batch.actions, table, DEFAULT, ["state"])
    om = macros(batch.balls[0], batch.on_table[0], table)
    if not om:
        raise InputError("no object ball on the table", "state", "balls")
    k = args.macro
    if not 0 <= k < len(om):
        raise InputError(f"--macro must be in 0..{len(om) - 1}", field="--macro")
    feature_sheet(batch.balls[0], batch.on_table[0], om[k], table, args.output)
    print(f"macro {k} of {len(om)}: {om[k].name}; wrote {args.output}")
    return 0


def cmd_train(args) -> int:
    # The CLI reaches up into learn/ lazily: ninepool_ti itself never imports torch.
    try:
        from learn import config as C
        from learn.train import fresh_dir, train
    except ImportError as e:
        raise ConfigError(f"training needs torch and the learn package: {e}") from None
    import time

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
        if not args.config_given:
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


def cmd_render(args) -> int:
    from .render import shot_picture
    from .shotio import load_shots
    from .shots import simulate_shots
    from .table import make_table

    batch = load_shots(args.input, args.table)
    if args.shot not in batch.ids:
        raise InputError(f"no shot with id {args.shot!r} in {args.input}", field="--shot")
    k = batch.ids.index(args.shot)
    table = make_table(batch.table)
    _set_arch(args)
    sl = slice(k, k + 1)
    res = simulate_shots(
        batch.balls[sl],
        batch.on_table[sl],
        batch.actions[sl],
        table=table,
        trace=True,
        ids=[args.shot],
    )
    a = batch.actions[k]
    title = f"{args.shot}: V0={a[0]:.2f} phi={a[1]:.1f} theta={a[2]:.0f} a={a[3]:.2f} b={a[4]:.2f}"
    pic = shot_picture(batch.balls[sl], batch.on_table[sl], res, 0, title, args.scale)
    pic.save(args.output)
    print(f"wrote {args.output}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ninepool",
        description="ninepool: a batched pool simulator and an agent that learns nine-ball.",
        epilog=UNITS,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    def add(name, help_, func):
        sp = sub.add_parser(
            name,
            help=help_,
            description=help_.replace("%%", "%"),  # help is %-formatted, a description not
            epilog=UNITS,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        sp.set_defaults(func=func)
        return sp

    s = add(
        "simulate", "simulate the shots of a JSON file in one batched kernel launch", cmd_simulate
    )
    s.add_argument("--input", required=True, help="shots JSON (see README: 'Shot files')")
    s.add_argument("--output", required=True, help="results JSON to write")
    s.add_argument("--table", choices=["9ft", "7ft"], help="override the file's table")
    s.add_argument(
        "--arch", choices=["cpu", "cuda"], help="Taichi backend (default: cuda if present)"
    )
    s.add_argument(
        "--trace", action="store_true", help="add each ball's sampled path [[x, y], ...]"
    )
    s.add_argument("--trace-step", type=float, default=0.02, help="path sampling step in s (0.02)")
    s.add_argument(
        "--rules",
        choices=["nine-ball"],
        help="judge each shot by WPA nine-ball rules (adds 'verdict'; optional per-shot "
        "'context': {break, push_out, fouls_in_a_row})",
    )

    r = add(
        "render", "draw one shot of a JSON file: table, balls and traced paths (PNG)", cmd_render
    )
    r.add_argument("--input", required=True, help="shots JSON")
    r.add_argument("--shot", required=True, help="id of the shot to draw")
    r.add_argument("--output", required=True, help="PNG to write")
    r.add_argument("--table", choices=["9ft", "7ft"], help="override the file's table")
    r.add_argument("--arch", choices=["cpu", "cuda"], help="Taichi backend")
    r.add_argument("--scale", type=float, default=300.0, help="pixels per metre (300)")
    e = add(
        "eval",
        "the paper's run-out protocol: random break, then the agent shoots until it "
        "misses or fouls; writes the run-out rate, its 95%% interval and Fig. 6",
        cmd_eval,
    )
    e.add_argument(
        "--agent",
        default="greedy",
        help="agent name (random, greedy, mcts, rl), optionally with options: "
        "greedy:sweep=true, mcts:robust=64,sweep=false",
    )
    e.add_argument("--games", type=_positive, default=200, help="games to play (200)")
    e.add_argument("--seed", type=int, default=0, help="seed: the same seed replays the same games")
    e.add_argument("--noise", default="none", help="execution noise: none, fastfiz, fastfiz*0.5")
    e.add_argument("--json", help="write the summary JSON here (and a PNG beside it)")
    e.add_argument("--png", help="write the distribution plot here")
    e.add_argument("--checkpoint", help="checkpoint for the rl agent")
    e.add_argument("--table", choices=["9ft", "7ft"], default="9ft")
    e.add_argument("--arch", choices=["cpu", "cuda"], help="Taichi backend")
    e.add_argument("--quiet", action="store_true", help="no progress bar")

    pl = add(
        "play", "play one run-out game and render it (GIF or MP4, plus a PNG summary)", cmd_play
    )
    pl.add_argument("--agent", default="greedy", help="as for eval: a name, options after ':'")
    pl.add_argument("--seed", type=int, default=0)
    pl.add_argument("--noise", default="none")
    pl.add_argument("--output", required=True, help="game.gif or game.mp4")
    pl.add_argument(
        "--mode", choices=["fps", "event"], default="fps", help="a frame per time step or per event"
    )
    pl.add_argument("--fps", type=_positive, default=20)
    pl.add_argument("--checkpoint", help="checkpoint for the rl agent")
    pl.add_argument("--table", choices=["9ft", "7ft"], default="9ft")
    pl.add_argument("--arch", choices=["cpu", "cuda"], help="Taichi backend")

    t = add(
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

    f = add(
        "features",
        "draw the ten input planes of the paper's Table I for a state (Fig. 1)",
        cmd_features,
    )
    f.add_argument("--state", required=True, help='state JSON: {"balls": {"cue": [x, y], ...}}')
    f.add_argument("--macro", type=int, default=0, help="which macro of Omega(s) (0 = easiest)")
    f.add_argument("--output", required=True, help="PNG sheet to write")
    return p


def _positive(s):
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, not {s!r}") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, not {s!r}")
    return v


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "command", None) == "train":
        args.config_given = "--config" in (argv if argv is not None else sys.argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return args.func(args)
    except NinepoolError as e:
        print(f"ninepool {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
