"""Self-play: the planner with the current nets plays the run-out protocol and emits tuples.

Game ``g`` of a run is a pure function of (seed, g) and the network weights: its break, the
planner's randomness and the execution noise all derive from them, so a resumed run replays an
interrupted game exactly and never duplicates or loses a tuple. Workers are processes started
with ``spawn`` (Taichi hangs in a forked child); each calls ``ti.init`` itself.
"""

from __future__ import annotations

import multiprocessing as mp
from dataclasses import dataclass, field

import numpy as np
import torch

from learn.agent import RLAgent
from learn.nets import build_net, default_micros
from learn.replay_buffer import Transition
from ninepool_ti.game import play_run, play_runs, rules
from ninepool_ti.physics import runtime


@dataclass
class GameLog:
    game_id: int
    transitions: list = field(default_factory=list)
    run_out: bool = False
    pocketed: int = 0
    shots: list = field(default_factory=list)  # per shot: dict for the action plots
    decision_s: float = 0.0
    sources: list = field(default_factory=list)  # per transition: one of SOURCES


#: Where a self-play tuple comes from (``GameLog.sources``, one per transition): the shot
#: played, a noisy replay of a tried root macro's best candidate (``replay_transitions``), or
#: the search's value of such a candidate (``value_transitions``).
SOURCES = ("played", "replay", "value")


def replay_transitions(d, state, game_id: int, per_macro: int) -> list:
    """Training tuples from the search's noisy replays (``Decision.robust_replays``): for each
    root macro among the robust candidates, its best candidate's first ``per_macro`` replays,
    each a transition ``(s, A, a, r, s', terminal)`` of the simulator under the noise, with
    ``a`` the candidate's micro (the best the search found for ``A``). Empty without replays.
    """
    rep = d.robust_replays
    if rep is None or per_macro <= 0 or len(d.robust_children) == 0:
        return []
    tree, macros = d.tree, d.state.omega
    owners = tree.sub_macro_index[tree.child_sub[d.robust_children]]
    out = []
    for k in np.unique(owners):
        cands = np.flatnonzero(owners == k)
        c = int(cands[np.argmax(d.robust_values[cands])])
        macro = macros[int(k)]
        micro = tree.child_micro[d.robust_children[c]].astype(np.float32)
        default = default_micros([macro])[0]
        for r in np.flatnonzero(rep.candidate == c)[:per_macro]:
            nxt = rep.next_state[r]
            out.append(
                Transition(
                    balls=state.balls.astype(np.float32),
                    on_table=state.on_table.copy(),
                    macro=macro,
                    micro=micro,
                    reward=float(rep.reward[r]),
                    next_balls=np.asarray(nxt.balls, np.float32),
                    next_on_table=np.asarray(nxt.on_table, bool).copy(),
                    terminal=bool(rep.terminal[r]),
                    default_micro=default,
                    game_id=game_id,
                )
            )
    return out


def value_transitions(d, state, game_id: int) -> list:
    """Training tuples from the search's own values (``Decision.robust_values``): for each root
    macro among the re-ranked candidates, one tuple with its best candidate's micro whose
    target is that candidate's value, the mean of ``r + gamma * max Q(s', .)`` over its noisy
    replays. It is stored as a terminal tuple (next state = the state) whose reward is the
    value, so the learner's target for it is the value itself. Empty without replays."""
    if d.robust_replays is None or len(d.robust_children) == 0:
        return []
    tree, macros = d.tree, d.state.omega
    owners = tree.sub_macro_index[tree.child_sub[d.robust_children]]
    balls = state.balls.astype(np.float32)
    out = []
    for k in np.unique(owners):
        cands = np.flatnonzero(owners == k)
        c = int(cands[np.argmax(d.robust_values[cands])])
        macro = macros[int(k)]
        out.append(
            Transition(
                balls=balls,
                on_table=state.on_table.copy(),
                macro=macro,
                micro=tree.child_micro[d.robust_children[c]].astype(np.float32),
                reward=float(d.robust_values[c]),
                next_balls=balls,
                next_on_table=state.on_table.copy(),
                terminal=True,
                default_micro=default_micros([macro])[0],
                game_id=game_id,
            )
        )
    return out


class _Collector:
    """A game's log and the ``on_shot`` callback that fills it (``play_game``)."""

    def __init__(self, game_id: int, replay_tuples: int, value_targets: bool):
        self.log = GameLog(game_id)
        self.replay_tuples = replay_tuples
        self.value_targets = value_targets

    def __call__(self, state, dec, rec):
        log, game_id = self.log, self.log.game_id
        v = rec.verdict
        macro, micro = dec.macro, np.asarray(dec.info["micro"], dtype=np.float64)
        decision = dec.info["decision"]
        added = [("replay", replay_transitions(decision, state, game_id, self.replay_tuples))]
        if self.value_targets:
            added.append(("value", value_transitions(decision, state, game_id)))
        for source, tuples in added:
            log.transitions += tuples
            log.sources += [source] * len(tuples)
        log.sources.append("played")
        log.transitions.append(
            Transition(
                balls=state.balls.astype(np.float32),
                on_table=state.on_table.copy(),
                macro=macro,
                micro=micro.astype(np.float32),
                reward=float(rules.reward(v)),
                next_balls=rec.results.final_xy[0].astype(np.float32),
                next_on_table=rec.results.on_table[0].copy(),
                terminal=not v.continues,
                default_micro=default_micros([macro])[0],
                game_id=game_id,
            )
        )
        on = state.ball_on
        log.shots.append(
            dict(
                pocket=macro.pocket,
                kind=macro.kind,
                dpsi=float(micro[0]),
                V0=float(micro[1]),
                theta=float(micro[2]),
                a=float(micro[3]),
                b=float(micro[4]),
                dist=float(np.hypot(*(state.balls[on] - state.balls[0]))),
                cue=[float(x) for x in state.balls[0]],
                reward=rules.reward(v),
            )
        )

    def finish(self, res) -> GameLog:
        self.log.run_out, self.log.pocketed = res.run_out, res.pocketed
        self.log.decision_s = float(sum(res.decision_s))
        return self.log


def play_game(
    agent: RLAgent,
    game_id: int,
    seed: int,
    noise=None,
    table=None,
    max_shots: int = 40,
    eps: float = 0.0,
    replay_tuples: int = 0,
    value_targets: bool = False,
) -> GameLog:
    """One game of the run-out protocol (``ninepool_ti.game.play_run``) collecting its tuples:
    the shot played, ``replay_tuples`` noisy replays per tried macro (``replay_transitions``)
    and, with ``value_targets``, one search-value tuple per tried macro (``value_transitions``).
    """
    agent.explore_eps = eps
    collect = _Collector(game_id, replay_tuples, value_targets)
    res = play_run(agent, game_id, seed, noise, table, max_shots=max_shots, on_shot=collect)
    return collect.finish(res)


def play_games(
    agent: RLAgent,
    game_ids,
    seed: int,
    noise=None,
    side_by_side: int = 8,
    max_shots: int = 40,
    eps: float = 0.0,
    replay_tuples: int = 0,
    value_targets: bool = False,
) -> list:
    """``play_game`` for each of ``game_ids``, ``side_by_side`` at a time with their searches'
    calls merged (``ninepool_ti.game.play_runs``): [GameLog] in the order of ``game_ids``.
    A decision's time is the batch's wall time over its decisions."""
    agent.explore_eps = eps
    game_ids = list(game_ids)
    collect = {g: _Collector(g, replay_tuples, value_targets) for g in game_ids}
    results = play_runs(
        agent,
        game_ids,
        seed,
        noise,
        None,
        side_by_side,
        max_shots,
        on_shot=lambda g, s, d, r: collect[g](s, d, r),
    )
    return [collect[g].finish(r) for g, r in zip(game_ids, results)]


# --- workers --------------------------------------------------------------------------------


class Worker:
    """One self-play worker (a spawned process or a Ray actor): Taichi on ``arch`` with
    ``threads`` CPU threads, and an agent whose net runs on CUDA too when the worker simulates
    there. Weights are loaded only when their version changes."""

    def __init__(self, cfg, threads: int, arch: str = "cpu"):
        torch.set_num_threads(max(1, threads))
        got = runtime.init(arch=arch, threads=threads)
        device = "cuda" if got == "cuda" and torch.cuda.is_available() else "cpu"
        net = build_net(cfg.net).to(device)  # RLAgent makes cuDNN repeatable on CUDA
        self.agent = RLAgent.from_config(net, cfg, noise=cfg.selfplay.noise, device=device)
        self.replay_tuples = cfg.selfplay.replay_tuples
        self.value_targets = cfg.selfplay.value_targets
        self.version = -1

    def play(self, version: int, weights, game_id, seed, noise, max_shots, eps) -> GameLog:
        """Game ``game_id`` with the weights of ``version``; ``weights()`` gives them (called
        only when the version changed)."""
        if version != self.version:
            self.agent.net.load_state_dict(weights())
            self.version = version
        return play_game(
            self.agent,
            game_id,
            seed,
            noise,
            None,
            max_shots,
            eps,
            self.replay_tuples,
            self.value_targets,
        )


_WORKER: list = []  # the worker of this pool process


def _pool_init(cfg, threads):
    _WORKER[:] = [Worker(cfg, threads)]


def _pool_play(args):
    version, weights, *game = args
    return _WORKER[0].play(version, lambda: weights, *game)


class SelfPlay:
    """Plays batches of games with the latest weights, in-process or on spawned workers."""

    def __init__(self, cfg, net):
        self.cfg = cfg
        self.net = net
        self.version = 0
        self.pool = None
        sp = cfg.selfplay
        self.local = RLAgent.from_config(net, cfg, noise=sp.noise)
        if sp.workers > 0:
            ctx = mp.get_context("spawn")
            self.pool = ctx.Pool(
                sp.workers,
                initializer=_pool_init,
                initargs=(cfg, sp.worker_cpus),
            )

    def play(self, game_ids, seed) -> list:
        sp = self.cfg.selfplay
        if self.pool is None and sp.side_by_side > 1:
            with torch.no_grad():
                return play_games(
                    self.local,
                    game_ids,
                    seed,
                    sp.noise,
                    sp.side_by_side,
                    sp.max_shots,
                    sp.exploration_macro_eps,
                    sp.replay_tuples,
                    sp.value_targets,
                )
        if self.pool is None:
            return [
                play_game(
                    self.local,
                    g,
                    seed,
                    sp.noise,
                    None,
                    sp.max_shots,
                    sp.exploration_macro_eps,
                    sp.replay_tuples,
                    sp.value_targets,
                )
                for g in game_ids
            ]
        self.version += 1
        weights = {k: v.detach().cpu() for k, v in self.net.state_dict().items()}
        jobs = [
            (self.version, weights, g, seed, sp.noise, sp.max_shots, sp.exploration_macro_eps)
            for g in game_ids
        ]
        logs = self.pool.map(_pool_play, jobs, chunksize=1)
        return sorted(logs, key=lambda lg: lg.game_id)

    def close(self):
        if self.pool is not None:
            self.pool.close()
            self.pool.join()
            self.pool = None
