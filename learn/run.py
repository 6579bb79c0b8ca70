"""A training run: its state and folder (``Run``), the loop both backends share, and the
finish (last checkpoint, plots, final evaluation, ``summary.json``).

A run directory holds ``config.yaml`` (resolved), ``metrics.jsonl`` (one row per iteration:
losses/..., charts/...; with ``train.async_updates``, a ``closing`` row after the last, for the
steps the learner process took after it), TensorBoard events when ``tensorboard`` is installed,
``ckpt.pt`` (nets, optimizer, replay, counters, RNG states; written atomically with a SHA-256),
``shots.jsonl`` (every self-play shot, for the action plots) and the plots. Killed at any
moment, ``--resume`` restarts from the last checkpoint: the games after it are replayed exactly
(game g is a function of the seed, g and the weights), so no game is lost and no tuple is
counted twice; the checkpoint records the bytes of each log that belong to it and the resume
cuts the logs back to them, so no row is lost or written twice either. A resume may change the
keys of ``config.RESUMABLE`` only; each change goes into ``config.yaml`` (as comments), the
checkpoint, ``summary.json`` and the next row of ``metrics.jsonl`` (``config_changes``).
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time

import numpy as np
import torch

from learn import config as C
from learn import weights
from learn.agent import RLAgent, load_player, mcts_like
from learn.learner import Learner, atomic_write, read_checkpoint
from learn.nets import Q_PARAMS, build_net, check_device
from learn.plots import plot_run
from learn.replay_buffer import ReplayBuffer, stack_transitions
from learn.selfplay import SelfPlay
from ninepool_ti import ConfigError, evaluate
from ninepool_ti.io import plot_hist


def _q_form(cfg) -> str:
    return cfg.q_residual_form if cfg.q_residual else "plain"


def init_net(net: torch.nn.Module, path: str) -> dict:
    """Load the parameters of ``path`` (a checkpoint, a weights file or "shipped") into
    ``net``; {"path", "sha256"} of the file. A missing file or a network of another shape is
    a one-line ConfigError. Where the file's Q head has another form than the config's
    (``net.q_residual``, ``net.q_residual_form``), its parameters mean something else there:
    the Q head keeps its fresh init (a residual Q starts at the prior) and the returned dict
    says so under "q_head"."""
    path = weights.DEFAULT if path == "shipped" else path
    src, _ = load_player(path)
    state = src.state_dict()
    info = {}
    if _q_form(src.cfg) != _q_form(net.cfg):
        state = {k: v for k, v in state.items() if not k.startswith(Q_PARAMS)}
        state.update({k: v for k, v in net.state_dict().items() if k.startswith(Q_PARAMS)})
        info["q_head"] = (
            f"not loaded: the file's Q is {_q_form(src.cfg)!r}, this config's {_q_form(net.cfg)!r}"
        )
    try:
        net.load_state_dict(state)
    except RuntimeError:
        raise ConfigError(
            f"train.init_from: {path} holds a network of another shape than this config's net"
        ) from None
    h = hashlib.sha256()
    with open(path, "rb") as f:
        h.update(f.read())
    return {"path": os.path.abspath(path), "sha256": h.hexdigest(), **info}


def _device(name: str) -> str:
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    return check_device(name, "train.device")


LOGS = ("metrics.jsonl", "shots.jsonl")


def _say(msg: str) -> None:
    print(f"ninepool train: {msg}", file=sys.stderr)


class Run:
    """The state of a training run and its folder.

    ``log(message)`` receives what a resume did to the logs (default: one line on stderr)."""

    def __init__(
        self,
        cfg: C.TrainConfig,
        run_dir: str,
        resume: bool = False,
        log=_say,
        refuse_done: bool = False,
    ):
        # refuse_done: a resume of a run that has all its iterations is refused (``train``'s,
        # the user's resume); not where a run is loaded to be read or a learner restarted.
        self.refuse_done = refuse_done
        self.cfg = cfg
        self.dir = run_dir
        self.log = log
        tc = cfg.train
        if tc.threads:
            torch.set_num_threads(tc.threads)
        self.device = _device(tc.device)
        torch.manual_seed(tc.seed)
        self.net = build_net(cfg.net)
        self.init = None  # {"path", "sha256"} of the weights the run started from
        if tc.init_from and not resume:
            self.init = init_net(self.net, tc.init_from)
        self.learner = Learner(self.net, cfg.learner, device=self.device)
        self.replay = ReplayBuffer(tc.replay_capacity)
        self.rng = np.random.default_rng([tc.seed, 17])
        self.iteration = 0
        self.games = 0
        self.run_outs = 0
        self.wall = 0.0
        self.history = []
        self.saved = None  # iteration of the checkpoint on disk
        self.config_changes = []  # [{"iteration", "changes"}] of every resume (config.yaml)
        self.resumed = {}  # what the first row after a resume records
        self.updates = None  # the learner process of train.async_updates (AsyncUpdates)
        self.ckpt = os.path.join(run_dir, "ckpt.pt")
        if resume:
            self._load()
        else:
            os.makedirs(run_dir, exist_ok=True)
            C.dump(cfg, os.path.join(run_dir, "config.yaml"))
            for f in LOGS:
                open(os.path.join(run_dir, f), "w").close()
        self.tb = None
        try:
            from torch.utils.tensorboard import SummaryWriter  # optional: tensorboard

            self.tb = SummaryWriter(os.path.join(run_dir, "tb"))
        except Exception:  # tensorboard not installed: metrics.jsonl only
            self.tb = None

    # --- checkpoints -------------------------------------------------------------------------
    def save(self):
        """The checkpoint, atomically. It records how many bytes of each log belong to it, so
        that the rows (written first) and the checkpoint form one commit: a resume cuts the
        logs back to those sizes."""
        extra = {
            "config": self.cfg.to_dict(),
            "config_changes": self.config_changes,
            "replay": self.replay.state_dict(),
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "counters": dict(
                iteration=self.iteration, games=self.games, run_outs=self.run_outs, wall=self.wall
            ),
            "logs": {f: os.path.getsize(os.path.join(self.dir, f)) for f in LOGS},
            "init": self.init,
        }
        try:
            self.learner.save_checkpoint(self.ckpt, extra)
        except OSError as e:
            raise self._write_error(self.ckpt, e) from None
        self.saved = self.iteration

    def _write_error(self, path: str, e: OSError) -> ConfigError:
        kept = (
            f"the checkpoint of iteration {self.saved} is kept, --resume goes on from it"
            if self.saved is not None
            else "no checkpoint was written yet"
        )
        return ConfigError(f"cannot write {path}: {e.strerror or e}; {kept}")

    def _load(self):
        ck = read_saved(self.dir, map_location=self.device)
        saved = C.from_dict(ck["extra"]["config"], self.ckpt)
        changes = C.resume_changes(saved, self.cfg)
        self.learner.load_state_dict(ck["learner"])
        self.replay.load_state_dict(ck["extra"]["replay"])
        self.rng.bit_generator.state = ck["extra"]["rng"]
        torch.set_rng_state(ck["extra"]["torch_rng"].cpu())  # map_location moved it with the net
        c = ck["extra"]["counters"]
        self.iteration, self.games, self.run_outs, self.wall = (
            c["iteration"],
            c["games"],
            c["run_outs"],
            c["wall"],
        )
        if self.refuse_done:
            nothing_left(self.iteration, self.cfg, self.dir)
        self.saved = self.iteration
        self.init = ck["extra"].get("init")
        self.config_changes = list(ck["extra"].get("config_changes", []))
        if changes:
            self.config_changes.append({"iteration": self.iteration, "changes": changes})
        self.resumed = {"resumed_from": self.iteration}
        if changes:
            self.resumed["config_changes"] = changes
        try:
            C.dump(self.cfg, os.path.join(self.dir, "config.yaml"), self.config_changes)
            self._restore_logs(ck["extra"].get("logs"))
        except OSError as e:
            raise self._write_error(e.filename or self.dir, e) from None

    def _restore_logs(self, sizes):
        """Cut each log back to the checkpoint: rows written after it belong to iterations that
        run again. ``sizes``: the bytes of each log the checkpoint recorded (None for a
        checkpoint written before it did: then rows of later iterations and a torn last line
        are dropped)."""
        sizes = sizes or {}
        for f in LOGS:
            path = os.path.join(self.dir, f)
            data = b""
            if os.path.exists(path):
                with open(path, "rb") as fh:
                    data = fh.read()
            size = sizes.get(f)
            # The checkpoint's rows are all there (they end in a newline): cut the rest.
            whole = size is not None and len(data) >= size and data[:size].endswith(b"\n")
            if whole or size == 0:
                extra = data[size:]
                if extra:
                    os.truncate(path, size)
                    n = extra.count(b"\n") + (not extra.endswith(b"\n"))
                    torn = "" if extra.endswith(b"\n") else ", the last one torn"
                    self.log(
                        f"{f}: dropped {n} row(s) written after the checkpoint of iteration "
                        f"{self.iteration}{torn} (those iterations run again)"
                    )
                if f == "metrics.jsonl":
                    self.history = _parse_rows(path, data[:size])
                continue
            if size is not None:
                self.log(
                    f"{f} is not the {size} bytes the checkpoint of iteration {self.iteration} "
                    f"counted ({len(data)} bytes): rows of earlier iterations may be missing"
                )
            if data and not data.endswith(b"\n"):
                data = data[: data.rfind(b"\n") + 1]
                self.log(f"{f}: dropped a torn last line")
            rows = _parse_rows(path, data)
            keep = [r for r in rows if r.get("iteration", 0) <= self.iteration]
            if len(keep) < len(rows):
                self.log(
                    f"{f}: dropped {len(rows) - len(keep)} row(s) of iterations after "
                    f"{self.iteration} (they run again)"
                )
            atomic_write(path, b"".join(json.dumps(r).encode() + b"\n" for r in keep))
            if f == "metrics.jsonl":
                self.history = keep

    # --- one iteration -----------------------------------------------------------------------
    def iterate(self, selfplay: SelfPlay) -> dict:
        cfg, tc = self.cfg, self.cfg.train
        t0 = time.perf_counter()
        if self.updates is not None:  # the learner process's latest weights, if they are back
            self.updates.refresh()
        t_refresh = time.perf_counter() - t0
        ids = list(range(self.games, self.games + cfg.selfplay.games_per_iteration))
        logs = selfplay.play(ids, tc.seed)
        t_play = time.perf_counter() - t0 - t_refresh
        tuples = [tr for lg in logs for tr in lg.transitions]
        arrays = stack_transitions(tuples) if tuples else None
        if arrays is not None:
            self.replay.add_batch(arrays)
        self.games += len(logs)
        iter_runs = sum(lg.run_out for lg in logs)
        self.run_outs += iter_runs
        losses = []
        t1 = time.perf_counter()
        if self.updates is not None:
            if arrays is not None:
                self.updates.add(arrays)
            losses = self.updates.take_losses()
        elif len(self.replay) >= tc.warmup_tuples:
            for _ in range(tc.updates_per_iteration):
                batch = self.replay.sample(cfg.learner.batch, self.rng)
                losses.append(self.learner.step(batch))
        t_learn = time.perf_counter() - t1 + t_refresh
        self.iteration += 1
        self.wall += time.perf_counter() - t0
        row = {
            "iteration": self.iteration,
            "games": self.games,
            "tuples": self.replay.total_added,
            "updates": self.learner.steps,
        }
        if losses:
            for k in losses[0]:
                row[f"losses/{k}"] = float(np.mean([x[k] for x in losses]))
        row["charts/run_out_rate"] = iter_runs / max(len(logs), 1)
        row["charts/pocketed_mean"] = float(np.mean([lg.pocketed for lg in logs]))
        row["charts/games_per_hour"] = self.games / max(self.wall, 1e-9) * 3600
        row["charts/decision_s"] = float(
            sum(lg.decision_s for lg in logs) / max(sum(len(lg.shots) for lg in logs), 1)
        )
        row["time/selfplay_s"] = t_play
        row["time/learn_s"] = t_learn
        if self.resumed:
            row.update(self.resumed)
            self.resumed = {}
        self._pending = (row, logs)
        return row

    def step(self, selfplay, extra=None) -> tuple:
        """One whole iteration: play and learn, add ``extra()`` (read once the games are
        played) to the row, commit it, run the periodic evaluation; returns (row, games,
        run_outs)."""
        row = self.iterate(selfplay)
        if extra is not None:
            row.update(extra())
        self.commit()
        after_iteration(self)
        return row, self.games, self.run_outs

    def commit(self):
        """The rows, then the checkpoint that counts them: a run killed between the two
        resumes from the previous checkpoint and cuts the logs back to it (``_restore_logs``),
        so no row is lost and none is written twice."""
        t0 = time.perf_counter()
        row, logs = self._pending
        tc = self.cfg.train
        self._append("metrics.jsonl", [row])
        it = self.iteration
        shots = [{"iteration": it, "game": g.game_id, **s} for g in logs for s in g.shots]
        self._append("shots.jsonl", shots)
        if self.iteration % max(tc.checkpoint_every, 1) == 0:
            self.save()
        # The run's wall time counts its logs and checkpoints too (the next row's games/hour;
        # a checkpoint of a full replay of 100,000 tuples is 49 MB).
        self.wall += time.perf_counter() - t0
        self.history.append(row)
        if self.tb is not None:
            for k, v in row.items():
                if "/" in k:
                    self.tb.add_scalar(k, v, self.iteration)

    def closing_row(self) -> None:
        """After the learner process's final state (``train.async_updates``): one more row of
        ``metrics.jsonl``, of the same iteration and marked ``"closing": true``, with the
        steps and losses that state brought after the last iteration's row, so that the log
        ends where the checkpoint and ``summary.json`` do. None if it brought no steps."""
        losses = self.updates.take_losses() if self.updates is not None else []
        last = self.history[-1]["updates"] if self.history else 0
        if self.learner.steps == last:
            return
        row = {
            "iteration": self.iteration,
            "games": self.games,
            "tuples": self.replay.total_added,
            "updates": self.learner.steps,
            "closing": True,
        }
        for k in losses[0] if losses else ():
            row[f"losses/{k}"] = float(np.mean([x[k] for x in losses]))
        self._append("metrics.jsonl", [row])
        self.history.append(row)
        if self.tb is not None:
            for k, v in row.items():
                if k.startswith("losses/"):
                    self.tb.add_scalar(k, v, self.iteration)

    def _append(self, name: str, rows: list) -> None:
        """Append JSON rows to a log and flush them to disk (before the checkpoint counts
        them)."""
        path = os.path.join(self.dir, name)
        try:
            with open(path, "ab") as f:
                f.write(b"".join(json.dumps(r).encode() + b"\n" for r in rows))
                f.flush()
                os.fsync(f.fileno())
        except OSError as e:
            raise self._write_error(path, e) from None


def _parse_rows(path: str, data: bytes) -> list:
    rows = []
    for i, line in enumerate(data.split(b"\n")):
        if line.strip():
            try:
                rows.append(json.loads(line))
            except ValueError:
                msg = f"{path}: line {i + 1} is not a JSON row; the log is damaged"
                raise ConfigError(msg) from None
    return rows


def nothing_left(iteration: int, cfg: C.TrainConfig, run_dir: str):
    """Refuses a resume of a run that has done ``train.iterations`` already: it would train
    nothing, yet print its totals as if it had (before anything in the run is touched)."""
    if iteration >= cfg.train.iterations:
        raise ConfigError(
            f"--resume: {run_dir} has run {iteration} iterations and train.iterations is "
            f"{cfg.train.iterations}: nothing left to train; give --iterations above {iteration}"
        )


def read_saved(run_dir: str, map_location="cpu") -> dict:
    """The checkpoint of a run directory (checked: ``read_checkpoint``), for ``--resume``."""
    path = os.path.join(run_dir, "ckpt.pt")
    if not os.path.exists(path):
        raise ConfigError(f"--resume: no checkpoint in {run_dir}")
    return read_checkpoint(path, map_location=map_location)


def loop(cfg: C.TrainConfig, iteration: int, step, progress: bool, on_iteration, ctx):
    """The outer loop of both backends: ``step()`` -> (row, games, run_outs) runs one
    iteration, until ``train.iterations`` or ``train.time_budget_s``, with the progress bar
    and ``on_iteration(ctx, row)``. A step may return an earlier iteration than the last one
    (a restarted learner resumed from its checkpoint): the bar follows it."""
    tc = cfg.train
    bar = None
    if progress:
        from tqdm import tqdm  # optional heavy dependency: loaded only for a progress bar

        # The bar runs to whichever ends the run first, the iterations or the time budget
        # (a budgeted run of 10,000 iterations would otherwise show 0% and an ETA of days).
        bar = tqdm(
            total=100.0,
            initial=_done(tc, iteration, 0.0),
            desc=f"train {cfg.name}",
            bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}{postfix}",
            dynamic_ncols=True,
        )
    t_start = time.perf_counter()
    loss = float("nan")  # the latest loss (an iteration whose steps did not come back has none)
    try:
        while iteration < tc.iterations:
            if tc.time_budget_s and time.perf_counter() - t_start > tc.time_budget_s:
                break
            row, games, run_outs = step()
            iteration = row["iteration"]
            if on_iteration is not None:
                on_iteration(ctx, row)
            loss = row.get("losses/loss_total", loss)
            if bar is not None:
                bar.n = _done(tc, iteration, time.perf_counter() - t_start)
                bar.set_postfix(  # counts as text: tqdm writes 10000 as "1e+4"
                    it=f"{iteration}/{tc.iterations}",
                    games=str(row["games"]),
                    tuples=str(row["tuples"]),
                    loss=f"{loss:.3f}" if loss == loss else "none yet",  # NaN: no step back
                    run_out=f"{run_outs / max(games, 1):.2f}",
                    gph=f"{row['charts/games_per_hour']:.0f}",
                )
    finally:
        if bar is not None:
            bar.close()


def _done(tc, iteration: int, elapsed: float) -> float:
    """Percent of the run done: of its iterations or of its time budget (which counts from
    this process's first iteration), whichever is further."""
    frac = iteration / tc.iterations
    if tc.time_budget_s:
        frac = max(frac, elapsed / tc.time_budget_s)
    return round(100.0 * min(frac, 1.0), 2)


def after_iteration(run: Run):
    """The periodic held-out evaluation (``train.eval_every``)."""
    tc = run.cfg.train
    if tc.eval_every and tc.eval_games and run.iteration % tc.eval_every == 0:
        _eval(run, tc.eval_games, "periodic")


def finish(run: Run, final_eval: bool, extra: dict | None = None) -> dict:
    """The last checkpoint, the plots, the final evaluation and ``summary.json``."""
    tc = run.cfg.train
    if run.iteration and run.saved != run.iteration:  # the final state is not on disk yet
        run.save()
    summary = {
        "run_dir": run.dir,
        "iterations": run.iteration,
        "games": run.games,
        "tuples": run.replay.total_added,
        "updates": run.learner.steps,
        "selfplay_run_out_rate": run.run_outs / max(run.games, 1),
        "wall_s": run.wall,
        **(extra or {}),
    }
    if run.config_changes:
        summary["config_changes"] = run.config_changes
    if run.init:
        summary["init_from"] = run.init
    summary["plots"] = plot_run(run.dir)
    if final_eval and tc.eval_games:  # 0 games: no evaluation (not an empty picture)
        summary["eval"] = _eval(run, tc.eval_games, "final")
    _write_json(os.path.join(run.dir, "summary.json"), summary)
    if run.tb is not None:
        run.tb.close()
    return summary


def _eval(run: Run, games: int, tag: str) -> dict:
    """The held-out run-out protocol for the current nets (and mcts on the same games when
    ``train.compare_mcts``); writes eval_TAG.json and the Fig. 6 picture eval_TAG.png."""
    cfg = run.cfg
    noise = cfg.selfplay.noise
    agent = RLAgent.from_config(run.net, cfg, noise=noise, device=run.device)
    seed = cfg.train.eval_seed
    side = cfg.selfplay.side_by_side  # as self-play plays its games
    res = evaluate(
        agent,
        games=games,
        seed=seed,
        noise=noise,
        progress=False,
        agent_name="rl",
        side_by_side=side,
    )
    res["iteration"] = run.iteration
    shown = [res]
    if cfg.train.compare_mcts:
        base = evaluate(
            mcts_like(cfg),
            games=games,
            seed=seed,
            noise=noise,
            progress=False,
            agent_name="mcts",
            side_by_side=side,
        )
        res["mcts"] = base
        shown.append(base)
    _write_json(os.path.join(run.dir, f"eval_{tag}.json"), res)
    plot_hist(
        shown,
        os.path.join(run.dir, f"eval_{tag}.png"),
        title=f"run-out protocol after {run.games} self-play games",
    )
    return res


def _write_json(path: str, obj) -> None:
    atomic_write(path, json.dumps(obj, indent=1).encode())
