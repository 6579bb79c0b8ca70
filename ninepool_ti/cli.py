"""``ninepool``: the command line. Every user mistake is one line on stderr and exit status 2.

Subcommands are found through the ``ninepool.commands`` entry-point group: each entry point
is a function ``add(subparsers)`` that adds its parser (with ``command``) and sets ``func``.
This package registers simulate, render, eval, play, features and fit-value; ``learn``
registers train.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import warnings
from importlib.metadata import entry_points

import numpy as np

from ninepool_ti import __version__
from ninepool_ti.agents import make_agent
from ninepool_ti.agents.registry import parse_spec, takes
from ninepool_ti.errors import InputError, NinepoolError, names
from ninepool_ti.game import evaluate, macros, play_run, value
from ninepool_ti.game.features import feature_sheet
from ninepool_ti.io.animation import game_picture, render_game
from ninepool_ti.io.html import HTML_SUFFIXES, write_replay, write_shot_page
from ninepool_ti.io.outputs import (
    Outputs,
    check_output,
    write_json,
    write_json_atomic,
)
from ninepool_ti.io.plots import plot_hist
from ninepool_ti.io.render import shot_picture
from ninepool_ti.io.shotfile import (
    TRACE_CHUNK,
    check_rules,
    load_shots,
    parse_shots,
    read_json,
    run_shots,
    simulate_file,
)
from ninepool_ti.physics import DEFAULT, is_noisy, make_table, noise_or_none, validate
from ninepool_ti.physics.noise import SEED_MAX

ENTRY_POINT_GROUP = "ninepool.commands"

UNITS = """conventions (the same as pooltool's):
  SI units. Table frame: origin at the corner of the playing surface at the cushion noses,
  x across the table (0..w), y along it (0..l); 9-ft: w = 1.27 m, l = 2.54 m; 7-ft: 0.9906 x 1.9812.
  Head string y = l/4 (break from behind it); foot spot (w/2, 3l/4).
  Ball ids: cue, 1..9. Pockets: lb (0,0) rb (w,0) lc (0,l/2) rc (w,l/2) lt (0,l) rt (w,l).
  A shot: V0 cue-stick speed (m/s, 0 < V0 <= 10); phi aim in degrees counter-clockwise from +x;
  theta cue elevation in degrees [0, 90); a, b tip offsets as fractions of R (a = +1 the left
  edge seen from behind the cue, b = +1 the top); a^2 + b^2 <= 0.36 (beyond is a miscue)."""


def json_text(obj) -> str:
    """``obj`` as JSON text: a top-level object's keys one per line, a list of objects or
    lists under it one item per line. Every piece goes through the C encoder: Python's
    ``indent`` encoder takes ~60 us per result record, most of a 50,000-shot ``simulate``."""
    if not isinstance(obj, dict):
        return json.dumps(obj)
    items = []
    for k, v in obj.items():
        if isinstance(v, list) and v and all(isinstance(x, (dict, list)) for x in v):
            items.append(f"{json.dumps(k)}: [\n" + ",\n".join(map(json.dumps, v)) + "\n]")
        else:
            items.append(f"{json.dumps(k)}: {json.dumps(v)}")
    return "{" + ",\n ".join(items) + "}\n"


__all__ = ["main", "build_parser", "command", "write_json_atomic"]

TRACE_STEP = 0.02  # s: --trace-step's default
TRACE_STEP_MIN = 1e-3  # s: --trace-step below a millisecond only makes files larger
SCALE_RANGE = (50.0, 2000.0)  # render --scale, pixels per metre: 2000 makes 2940 x 5480 px
SCALE_DEFAULT = 300.0
FPS_MAX = 120
FPS_DEFAULT = 20


def _set_arch(args):
    if getattr(args, "arch", None):
        os.environ["NINEPOOL_ARCH"] = args.arch


def _checked(batch, table, path):
    """Refuse (naming ``path``) anything in ``batch`` that cannot be simulated."""
    try:
        validate(batch.balls, batch.on_table, batch.actions, table, DEFAULT, batch.ids)
    except InputError as e:
        raise e.in_file(path) from None


def cmd_simulate(args) -> int:
    if args.trace_step is not None and not args.trace:
        raise InputError(
            "applies only with --trace: add --trace, or drop --trace-step", field="--trace-step"
        )
    check_output(args.output, "--output", (".json",))
    if os.path.exists(args.output) and os.path.exists(args.input):
        if os.path.samefile(args.input, args.output):
            raise InputError(
                f"is the --input file {args.input}: write the results elsewhere", field="--output"
            )
    batch = load_shots(args.input, args.table)
    table = make_table(batch.table)
    _checked(batch, table, args.input)
    if args.rules:
        try:
            check_rules(batch)
        except InputError as e:
            raise e.in_file(args.input) from None
    _noise(batch.noise)
    _set_arch(args)
    out = simulate_file(
        batch,
        table,
        judge=bool(args.rules),
        trace_step=(args.trace_step or TRACE_STEP) if args.trace else None,
        progress=sys.stderr.isatty() and not getattr(args, "quiet", False),
    )
    with Outputs() as o:
        with open(o.path(args.output), "w") as f:
            f.write(json_text({"table": table.name, "results": out}))
    print(f"simulated {len(out)} shot(s) -> {args.output}")
    return 0


def _noise(name, option="noise"):
    try:
        return noise_or_none(name)
    except NinepoolError as e:
        raise InputError(str(e), field=option) from None


def _make_agent(args):
    """The agent of ``--agent`` (a name or ``name:key=value,...``), with ``--noise`` for the
    planners and ``--checkpoint`` for rl (refused where the spec names one too)."""
    kw = {"checkpoint": args.checkpoint} if args.checkpoint else {}
    name, options = parse_spec(args.agent)
    if args.checkpoint and not takes(name, "checkpoint"):
        raise InputError(
            f"applies to --agent rl only (agent {name!r} plays without weights)",
            field="--checkpoint",
        )
    if args.checkpoint and "checkpoint" in options:
        raise InputError(
            f"given twice: --agent {args.agent[:80]!r} names a checkpoint too; keep one",
            field="--checkpoint",
        )
    return make_agent(args.agent, noise=args.noise, **kw)


def _games(n: int) -> str:
    """ "1 game", "5 games"."""
    return f"{n} game{'' if n == 1 else 's'}"


def cmd_eval(args) -> int:
    # Every output is checked before the first game: a bad path must not cost the games.
    if args.json is not None:  # "" too: refused, not taken for no file
        check_output(args.json, "--json", (".json",))
    png = args.png
    if png is None and args.json:  # the plot beside the JSON
        png = os.path.splitext(args.json)[0] + ".png"
    if png is not None:
        check_output(png, "--png" if args.png is not None else "--json", (".png",))
    _noise(args.noise, "--noise")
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
        side_by_side=_side_by_side(args),
    )
    if args.checkpoint:  # what was evaluated, where the spec does not say it
        summary["checkpoint"] = args.checkpoint
    summary["command"] = "ninepool " + " ".join(args.argv)
    with Outputs() as out:  # the JSON and its PNG, both or neither
        if args.json:
            write_json(out.path(args.json), summary)
        if png:
            plot_hist([summary], out.path(png))
    lo, hi = summary["run_out_ci95"]
    written = [f for f in (args.json, png) if f]
    weights = f" --checkpoint {args.checkpoint}" if args.checkpoint else ""
    print(
        f"{args.agent}{weights} ({args.noise}): run-out {summary['run_out_rate']:.1%} "
        f"[{lo:.1%}, {hi:.1%}] over {_games(args.games)}; hist {summary['consecutive_hist']}; "
        f"{summary['mean_decision_s'] * 1e3:.0f} ms/decision"
        + (f"; wrote {', '.join(written)}" if written else "")
    )
    return 0


def cmd_play(args) -> int:
    page = os.path.splitext(args.output)[1].lower() in HTML_SUFFIXES  # one file, no PNG
    for flag, given in (("--fps", args.fps), ("--mode", args.mode)):
        if page and given is not None:  # the page plays in real time, scrubbed by the user
            raise InputError(
                f"applies to a GIF or MP4 only, not to a replay page ({args.output}): drop it",
                field=flag,
            )
    if args.fps is not None and args.fps > FPS_MAX:
        raise InputError(f"must be at most {FPS_MAX}, not {args.fps}", field="--fps")
    check_output(args.output, "--output", (".gif", ".mp4") + HTML_SUFFIXES)
    png = os.path.splitext(args.output)[0] + ".png"
    if not page:
        try:
            check_output(png, "--output", (".png",))
        except InputError as e:  # a file the user did not name: say what it is
            raise InputError(
                f"the summary picture written beside it, {png}: {e.message}", field="--output"
            ) from None
    _noise(args.noise, "--noise")
    _set_arch(args)
    table = make_table(args.table)
    agent = _make_agent(args)
    r = play_run(agent, 0, args.seed, args.noise, table, keep=True)
    names = (args.agent,)  # the run-out protocol has one player
    what = "ran out" if r.run_out else f"pocketed {r.pocketed} then missed"
    with Outputs() as out:
        if page:
            title = f"{args.agent}, seed {args.seed}, noise {args.noise}: {what}"
            write_replay(r.records, out.path(args.output), table, names=names, title=title)
        else:
            render_game(
                r.records,
                table,
                out.path(args.output),
                mode=args.mode or "fps",
                fps=args.fps or FPS_DEFAULT,
                names=names,
            )
            game_picture(r.records, table, out.path(png), names=names)
    wrote = args.output if page else f"{args.output} and {png}"
    print(f"{args.agent}: {what} in {r.shots} shot(s); wrote {wrote}")
    return 0


def cmd_features(args) -> int:
    check_output(args.output, "--output", (".png",))
    doc = read_json(args.state)
    if not isinstance(doc, dict) or "balls" not in doc:
        raise InputError('the state must be {"balls": {"cue": [x, y], ...}}', source=args.state)
    unknown = set(doc) - {"balls", "table"}
    if unknown:
        raise InputError(f"unknown key(s) {names(unknown)}", source=args.state)
    shot = {"id": "state", "balls": doc["balls"], "action": {"V0": 1.0, "phi": 0.0}}
    try:
        batch = parse_shots({"table": doc.get("table", "9ft"), "shots": [shot]})
        table = make_table(batch.table)
        validate(batch.balls, batch.on_table, batch.actions, table, DEFAULT, ["state"])
    except InputError as e:  # the state file, not a shot of one: no shot id
        raise InputError(e.message, None, e.field, e.source or args.state) from None
    om = macros(batch.balls[0], batch.on_table[0], table)
    if not om:
        raise InputError("no object ball on the table", None, "balls", args.state)
    k = args.macro
    if not 0 <= k < len(om):
        raise InputError(f"must be in 0..{len(om) - 1} for this state", field="--macro")
    with Outputs() as out:
        feature_sheet(batch.balls[0], batch.on_table[0], om[k], table, out.path(args.output))
    print(f"macro {k} of {len(om)}: {om[k].name}; wrote {args.output}")
    return 0


def cmd_render(args) -> int:
    check_output(args.output, "--output", (".png",) + HTML_SUFFIXES)
    if args.scale is not None and os.path.splitext(args.output)[1].lower() in HTML_SUFFIXES:
        raise InputError(  # the page scales to its window
            f"applies to a PNG only, not to a replay page ({args.output}): drop it",
            field="--scale",
        )
    batch = load_shots(args.input, args.table)
    if args.shot not in batch.ids:
        ids = ", ".join(map(repr, batch.ids[:8])) + (", ..." if len(batch.ids) > 8 else "")
        raise InputError(
            f"no shot with id {args.shot!r} in {args.input} (its ids: {ids})", field="--shot"
        )
    k = batch.ids.index(args.shot)
    table = make_table(batch.table)
    one = batch.part(k, k + 1)
    _checked(one, table, args.input)
    _noise(batch.noise)
    _set_arch(args)
    res = run_shots(batch, table, [k], trace=True)  # the file's noise: the path simulate gives
    a = res.actions[0]  # as played
    title = f"{args.shot}: V0={a[0]:.2f} phi={a[1]:.1f} theta={a[2]:.0f} a={a[3]:.2f} b={a[4]:.2f}"
    played = f"as played under {batch.noise} noise, seed {batch.seed}"
    with Outputs() as out:
        if os.path.splitext(args.output)[1].lower() in HTML_SUFFIXES:
            title += f" ({played})" if is_noisy(batch.noise) else ""
            write_shot_page(one.balls, one.on_table, res, out.path(args.output), args.shot, title)
        else:
            scale = SCALE_DEFAULT if args.scale is None else args.scale
            pic = shot_picture(one.balls, one.on_table, res, 0, title, scale)
            if is_noisy(batch.noise):
                pic.text(played, row=1)
            pic.save(out.path(args.output))
    print(f"wrote {args.output}")
    return 0


class Parser(argparse.ArgumentParser):
    """argparse, with a mistake reported in one line (not the whole usage) and exit 2."""

    def error(self, message):
        message = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def cmd_fit_value(args) -> int:
    check_output(args.out, "--out", (".json",))
    noise = _noise(args.noise, "--noise")
    _set_arch(args)
    agent = _make_agent(args)
    bar = None
    if not args.quiet:
        from tqdm import tqdm  # optional heavy dependency: loaded only for a progress bar

        bar = tqdm(total=args.games, desc=f"fit-value {args.agent}", unit="game")
    X, y, _, results = value.collect(
        agent,
        range(args.games),
        args.seed,
        noise,
        make_table(args.table),
        side_by_side=_side_by_side(args),
        on_game=None if bar is None else (lambda r: bar.update(1)),
    )
    if bar is not None:
        bar.close()
    if len(y) == 0 or y.min() == y.max():  # all lost, or all run out: nothing to fit
        raise InputError(
            f"all {len(y)} positions of the {args.games} game(s) had one outcome: "
            "play more games (--games) to fit a value"
        )
    run_out = float(np.mean([r.run_out for r in results]))
    provenance = {
        "agent": args.agent,
        "games": args.games,
        "seed": args.seed,
        "noise": args.noise,
        "table": args.table,
        "positions": int(len(y)),
        "run_out_rate": run_out,
        "positions_that_ran_out": float(y.mean()),
        "command": "ninepool " + " ".join(args.argv),
    }
    if getattr(agent, "value", None) is not None:  # the model it searched with, whole
        provenance["searched_with_value"] = agent.value.record()
    write_json_atomic(args.out, value.RunOutValue(value.fit(X, y), provenance).record())
    print(
        f"{args.agent} ({args.noise}): run-out {run_out:.1%} over {_games(args.games)}; "
        f"V fitted to {len(y)} positions ({y.mean():.1%} of them ran out); wrote {args.out}"
    )
    return 0


def command(sub, name: str, help_: str, func) -> argparse.ArgumentParser:
    """Add subcommand ``name`` (its ``--help`` shows ``help_`` and the conventions)."""
    sp = sub.add_parser(
        name,
        help=help_,
        description=help_.replace("%%", "%"),  # help is %-formatted, a description not
        epilog=UNITS,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sp.set_defaults(func=func)
    return sp


def add_simulate(sub) -> None:
    s = command(
        sub,
        "simulate",
        "simulate the shots of a JSON file in one batched kernel launch",
        cmd_simulate,
    )
    s.add_argument("--input", required=True, help="shots JSON (see README: 'Shot files')")
    s.add_argument(
        "--output", required=True, help="results JSON to write (.json; folders are made)"
    )
    s.add_argument("--table", choices=["9ft", "7ft"], help="override the file's table")
    s.add_argument(
        "--arch", choices=["cpu", "cuda"], help="Taichi backend (default: cuda if present)"
    )
    s.add_argument(
        "--trace",
        action="store_true",
        help="add each ball's sampled path [[x, y], ...]; traced shots are simulated "
        f"{TRACE_CHUNK} at a time, so the event buffers stay bounded whatever the number "
        "of shots (the file takes about 40 kB a shot of three balls at the default step)",
    )
    s.add_argument(
        "--trace-step",
        type=_number_in(TRACE_STEP_MIN, math.inf, "s"),
        help=f"with --trace: path sampling step in s ({TRACE_STEP:g}; at least {TRACE_STEP_MIN:g})",
    )
    s.add_argument(
        "--rules",
        choices=["nine-ball"],
        help="judge each shot by WPA nine-ball rules (adds 'verdict'; optional per-shot "
        "'context': {break, push_out, fouls_in_a_row})",
    )


def add_render(sub) -> None:
    r = command(
        sub,
        "render",
        "draw one shot of a JSON file: table, balls and traced paths (PNG, or an HTML replay)",
        cmd_render,
    )
    r.add_argument("--input", required=True, help="shots JSON")
    r.add_argument("--shot", required=True, help="id of the shot to draw")
    r.add_argument(
        "--output",
        required=True,
        help="PNG to write (.png), or a replay page (.html); folders are made",
    )
    r.add_argument("--table", choices=["9ft", "7ft"], help="override the file's table")
    r.add_argument("--arch", choices=["cpu", "cuda"], help="Taichi backend")
    r.add_argument(
        "--scale",
        type=_number_in(*SCALE_RANGE, "pixels per metre"),
        default=None,
        help=f"PNG only: pixels per metre ({SCALE_DEFAULT:g}; "
        f"{SCALE_RANGE[0]:g} to {SCALE_RANGE[1]:g})",
    )


def add_eval(sub) -> None:
    e = command(
        sub,
        "eval",
        "the paper's run-out protocol: random break, then the agent shoots until it "
        "misses or fouls; writes the run-out rate, its 95%% interval and Fig. 6",
        cmd_eval,
    )
    e.add_argument(
        "--agent",
        default="greedy",
        help="agent name (random, greedy, mcts, rl), optionally with options: "
        "greedy:sweep=true, mcts:robust=64,sweep=false, rl:budget=checkpoint (rl searches "
        "with mcts's budget unless told to use the one it was trained with) (greedy)",
    )
    e.add_argument("--games", type=_positive, default=200, help="games to play (200)")
    e.add_argument(
        "--side-by-side",
        type=_positive,
        default=1,
        metavar="B",
        help="play B games at a time, their searches' simulations and network passes merged "
        "(faster; the same games; ms/decision is then wall time over decisions, "
        "compilation left out) (1)",
    )
    e.add_argument(
        "--seed",
        type=_seed,
        default=0,
        help="seed in [0, 2^64): the same seed replays the same games (rl's on the same kind "
        "of CPU: README) (0)",
    )
    e.add_argument(
        "--noise",
        default="fastfiz",
        help="execution noise of the shots: fastfiz (default, the computer-pool tournaments'), "
        "none, fastfiz*0.5",
    )
    e.add_argument(
        "--json", help="write the summary JSON here (.json; and a PNG beside it unless --png)"
    )
    e.add_argument("--png", help="write the distribution plot here (.png)")
    e.add_argument(
        "--checkpoint",
        help="rl only: a training checkpoint or weights file (default: the shipped weights)",
    )
    e.add_argument(
        "--table", choices=["9ft", "7ft"], default="9ft", help="the table played on (9ft)"
    )
    e.add_argument("--arch", choices=["cpu", "cuda"], help="Taichi backend")
    e.add_argument("--quiet", action="store_true", help="no progress bar")


def add_play(sub) -> None:
    pl = command(
        sub,
        "play",
        "play one run-out game and render it (GIF or MP4, plus a PNG summary; or one HTML "
        "replay page)",
        cmd_play,
    )
    pl.add_argument(
        "--agent", default="greedy", help="as for eval: a name, options after ':' (greedy)"
    )
    pl.add_argument("--seed", type=_seed, default=0, help="seed in [0, 2^64) (0)")
    pl.add_argument(
        "--noise", default="fastfiz", help="execution noise: fastfiz (default), none, fastfiz*0.5"
    )
    pl.add_argument("--output", required=True, help="game.gif, game.mp4 or game.html")
    pl.add_argument(
        "--mode",
        choices=["fps", "event"],
        help="GIF or MP4 only: a frame per time step or per event (fps)",
    )
    pl.add_argument(
        "--fps",
        type=_positive,
        help=f"GIF or MP4 only: frames per second ({FPS_DEFAULT}; at most {FPS_MAX})",
    )
    pl.add_argument(
        "--checkpoint",
        help="rl only: a training checkpoint or weights file (default: the shipped weights)",
    )
    pl.add_argument(
        "--table", choices=["9ft", "7ft"], default="9ft", help="the table played on (9ft)"
    )
    pl.add_argument("--arch", choices=["cpu", "cuda"], help="Taichi backend")


def add_features(sub) -> None:
    f = command(
        sub,
        "features",
        "draw the ten input planes of the paper's Table I for a state (Fig. 1)",
        cmd_features,
    )
    f.add_argument("--state", required=True, help='state JSON: {"balls": {"cue": [x, y], ...}}')
    f.add_argument("--macro", type=int, default=0, help="which macro of Omega(s) (0 = easiest)")
    f.add_argument("--output", required=True, help="PNG sheet to write (.png)")


def add_fit_value(sub) -> None:
    f = command(
        sub,
        "fit-value",
        "learn a run-out value V(s) from AGENT's games: every position it shot from is "
        "labelled by whether its game ran out, and a logistic model over the position's "
        "features (ninepool_ti.game.value) is fitted to them; writes it as JSON, which "
        "--agent mcts:value=FILE (or rl:value=FILE) then searches with",
        cmd_fit_value,
    )
    f.add_argument("--agent", default="mcts", help="the player whose games are fitted (mcts)")
    f.add_argument("--games", type=_positive, default=6000, help="games to play (6000)")
    f.add_argument("--seed", type=_seed, default=5001, help="seed in [0, 2^64) (5001)")
    f.add_argument("--noise", default="fastfiz", help="execution noise (fastfiz)")
    f.add_argument(
        "--side-by-side", type=_positive, default=16, metavar="B", help="games at a time (16)"
    )
    f.add_argument("--out", required=True, help="the model to write (.json)")
    f.add_argument(
        "--checkpoint", help="rl only: a training checkpoint or weights file (the shipped)"
    )
    f.add_argument(
        "--table", choices=["9ft", "7ft"], default="9ft", help="the table played on (9ft)"
    )
    f.add_argument("--arch", choices=["cpu", "cuda"], help="Taichi backend")
    f.add_argument("--quiet", action="store_true", help="no progress bar")


BUILTIN = {
    "simulate": add_simulate,
    "render": add_render,
    "eval": add_eval,
    "play": add_play,
    "features": add_features,
    "fit-value": add_fit_value,
}


def _commands() -> dict:
    """name -> add(subparsers): the entry-point group, and this package's own commands where
    the group lacks them (a source tree that was never installed)."""
    found = {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}
    out = dict(BUILTIN)
    for name, ep in sorted(found.items()):
        if name not in BUILTIN:
            out[name] = ep
    return out


def build_parser(load_plugins: bool = True) -> argparse.ArgumentParser:
    """The ``ninepool`` parser. ``load_plugins=False`` names the other packages' commands
    without importing them (``main`` does so when a command of this package is asked for:
    ``learn``'s ``train`` would import torch, 1.5 s, before every ``simulate``)."""
    p = Parser(
        prog="ninepool",
        description="ninepool: a batched pool simulator and an agent that learns nine-ball.",
        epilog=UNITS,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"ninepool {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name, add in _commands().items():
        if not callable(add) and not load_plugins:
            sub.add_parser(name, help=f"(run 'ninepool {name} --help')")
            continue
        if not callable(add):  # an entry point: import its package now
            try:
                add = add.load()
            except ImportError as e:
                print(f"ninepool: command {name!r} unavailable: {e}", file=sys.stderr)
                continue
        add(sub)
    return p


def _number_in(lo: float, hi: float, unit: str):
    """An argparse type: a finite number in [lo, hi]."""

    def parse(text):
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not (math.isfinite(v) and lo <= v <= hi):
            span = f"at least {lo:g}" if hi == math.inf else f"from {lo:g} to {hi:g}"
            raise argparse.ArgumentTypeError(f"must be a number {span} {unit}, not {text!r}")
        return v

    return parse


def _seed(text):
    try:
        v = int(text)
    except ValueError:
        v = -1
    if not 0 <= v <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, 2^64), not {text!r}")
    return v


def _positive(s):
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, not {s!r}") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, not {s!r}")
    return v


def _side_by_side(args) -> int:
    """``--side-by-side``, said when the user gave more than ``--games`` (all the games then
    run at once, and ms/decision, wall time over decisions, reads high); a default above a
    small ``--games`` is not the user's doing, and is not said."""
    given = any(a.startswith("--side-by-side") for a in getattr(args, "argv", ()))
    if given and args.side_by_side > args.games:
        warnings.warn(
            f"--side-by-side {args.side_by_side} is more than --games {args.games}: "
            f"the {args.games} game(s) run at once",
            stacklevel=2,
        )
    return min(args.side_by_side, args.games)


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    """The CLI's warnings: one line on stderr, without the source line Python adds."""
    print(f"ninepool: warning: {' '.join(str(message).split())}", file=file or sys.stderr)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    warnings.showwarning = _one_line_warning
    first = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(load_plugins=first not in BUILTIN)
    args, extra = parser.parse_known_args(argv)
    if extra:  # said by the command's name (argparse leaves them to the top parser)
        prog = f"ninepool {args.command}" if getattr(args, "command", None) else "ninepool"
        parser.exit(
            2,
            f"{prog}: error: unrecognized arguments: {' '.join(extra)} (see {prog} --help)\n",
        )
    args.argv = argv
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return args.func(args)
    except NinepoolError as e:
        message = " ".join(str(e).split())  # one line, whatever the message quotes
        print(f"ninepool {args.command}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
