"""The paper's run-out protocol (§IV, Fig. 6): a random break, then the agent shoots until it
misses or fouls. Records how many balls it pocketed in a row and whether it ran out.

Protocol details the paper leaves open, fixed here:
- the break: the cue ball at a uniform spot behind the head string (one ball from the rails),
  V0 uniform in [6.5, 8] m/s at the 1-ball's centre plus a N(0, 0.5 deg) aim error;
- whatever the break does, the agent plays next: balls pocketed on it stay down, a 9 that
  drops is spotted, a scratched cue ball is in hand (the agent places it);
- a shot continues the run when it is a legal pot (rules.judge); the run ends on a miss or a
  foul; a run-out is a game the agent ends by legally pocketing the 9 (an early 9 counts);
- ``consecutive_hist[k]`` counts games in which the agent pocketed k object balls before its
  run ended (run-outs in bin 9, whatever the break dropped).
Each game draws from its own generator seeded by (seed, game), so a run is reproducible and a
game's result does not depend on which other games were played.
A decision's time leaves out the Taichi kernels' compilation on their first launch in the
process (``physics.runtime.compile_seconds``), so ``mean_decision_s`` is the steady cost.
``play_runs`` (and ``evaluate(..., side_by_side=B)``) play B games side by side, each game's
search calls merged with the others' (``search.run_batch``): the same games, the same
outcomes where the agent's evaluator is exact (``mcts``, the shipped ``rl``); a decision's time
is then the batch's wall time over its decisions, compilation left out.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ninepool_ti.errors import ConfigError, InputError, is_whole
from ninepool_ti.game import rules
from ninepool_ti.game.racks import OTHER_SPOTS, OTHERS, rack_spots
from ninepool_ti.game.state import apply_verdict, new_game, place_cue_ball, play_shot
from ninepool_ti.physics import runtime
from ninepool_ti.physics.noise import SEED_MAX, box_muller, noise_or_none, uniforms
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.table import Table, make_table
from search import run_batch, run_steps


@dataclass
class GameResult:
    game: int
    pocketed: int  # object balls pocketed by the agent in its run
    run_out: bool
    shots: int
    decision_s: list = field(default_factory=list)
    records: list = field(default_factory=list)  # ShotRecords (break first) when kept
    # Shots of the agent stopped at the simulator's event cap (PhysicsParams.max_events) with
    # balls still moving: the game goes on from where they were (a fuzzer met 1 in 1.2 million).
    truncated: int = 0


def wilson(k: int, n: int, z: float = 1.96):
    """Wilson score interval for a binomial proportion k/n."""
    if n == 0:
        return [0.0, 1.0]
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return [max(0.0, c - h), min(1.0, c + h)]


def break_setup(rng: np.random.Generator, table: Table):
    """The break before it is played: rack, the cue ball at random behind the head string and
    a hard stroke at the 1. Returns (state with the cue ball placed, action [5])."""
    state = new_game(rng, table)
    x, y, dphi, v0 = _break_draws(rng, table)
    # place_cue_ball without its check: 2R from the rails behind the head string, with the
    # rack at the foot, is a valid spot by construction (and the check costs as much as a rack).
    xy = np.array([x, y])
    state.balls[0], state.on_table[0], state.ball_in_hand = xy, True, False
    d = state.balls[1] - xy
    phi = np.degrees(np.arctan2(d[1], d[0])) + dphi
    return state, np.array([v0, phi, 0.0, 0.0, 0.0])


def _break_draws(rng: np.random.Generator, table: Table):
    """The break's draws after the rack's: cue ball x, y, the aim's error and the speed."""
    R = DEFAULT.ball.R
    x = rng.uniform(2 * R, table.w - 2 * R)
    y = rng.uniform(2 * R, table.head_string)
    return x, y, rng.normal(0.0, 0.5), rng.uniform(6.5, 8.0)


# The counter-based hash's seed for the environment's breaks (``break_setups``); the shots'
# execution noise hashes with another (envs.core.NOISE_SEED), so the two never share draws.
BREAK_SEED = 29
_BREAK_DRAWS = len(OTHERS) + 5  # the rack's order, the cue ball's x and y, two for the aim, V0


def break_setups(keys, table: Table):
    """The environment's breaks, one per episode key, as arrays: (balls [n, 10, 2], on_table
    [n, 10], actions [n, 5]). ``break_setup``'s break (a random rack, the cue ball uniform
    behind the head string one ball from the rails, V0 uniform in [6.5, 8] m/s at the 1-ball
    plus a N(0, 0.5 deg) aim error), drawn from the counter-based hash of ``noise.py`` (seed
    ``BREAK_SEED``, counter = the key) for every key at once: a key's break does not depend on
    the others in the batch. (A numpy Generator per key cost ~18 us a break, a fifth of a
    vector step of 1,024 tables.)"""
    R = DEFAULT.ball.R
    keys = np.asarray(keys)
    if keys.ndim > 1 or (
        keys.size and (not np.issubdtype(keys.dtype, np.integer) or (keys < 0).any())
    ):
        raise InputError("episode keys must be a list of whole numbers >= 0")
    keys = keys.reshape(-1).astype(np.uint64)
    n = len(keys)
    u = uniforms(BREAK_SEED, keys, _BREAK_DRAWS)  # [n, 12] in (0, 1)
    k = len(OTHERS)
    order = np.asarray(OTHERS)[np.argsort(u[:, :k], axis=1, kind="stable")]  # a uniform shuffle
    spots = rack_spots(table, R)
    balls = np.zeros((n, 10, 2))
    balls[:, 0, 0] = 2 * R + u[:, k] * (table.w - 4 * R)
    balls[:, 0, 1] = 2 * R + u[:, k + 1] * (table.head_string - 2 * R)
    balls[:, 1], balls[:, 9] = spots[0], spots[4]
    balls[np.arange(n)[:, None], order] = spots[OTHER_SPOTS]
    dphi = 0.5 * box_muller(u[:, k + 2 : k + 4])[:, 0]  # the aim's error, N(0, 0.5 deg)
    d = balls[:, 1] - balls[:, 0]
    actions = np.zeros((n, 5))
    actions[:, 0] = 6.5 + 1.5 * u[:, k + 4]
    actions[:, 1] = np.degrees(np.arctan2(d[:, 1], d[:, 0])) + dphi
    return balls, np.ones((n, 10), bool), actions


def break_outcome(state, final_xy, on_table, verdict, table: Table):
    """The state the agent plays from after a break from ``state`` that left the balls at
    ``final_xy`` [10, 2] / ``on_table`` [10] with the referee's ``verdict``: whatever happened
    the agent plays next (a 9 that dropped is spotted, a scratched or fouled cue ball is in
    hand)."""
    keep_turn = rules.Verdict(
        legal=True,
        continues=True,
        spot_nine=bool(state.on_table[9] and not on_table[9]),
        ball_in_hand=not on_table[0] or verdict.ball_in_hand,
    )
    nxt = apply_verdict(state, final_xy, on_table, keep_turn, table)
    nxt.push_out_allowed = False
    return nxt


def break_outcomes(final_xy, on_table, fouled, table: Table):
    """``break_outcome`` of breaks from full racks whose verdicts' ``ball_in_hand`` is
    ``fouled`` [n] (``rules.break_fouls_batch``), as arrays: (balls [n, 10, 2], on_table
    [n, 10], ball_in_hand [n]) of the states the agent plays from."""
    balls = np.array(final_xy, float)
    on = np.array(on_table, bool)
    for j in np.nonzero(~on[:, 9])[0].tolist():  # the 9 dropped: spotted
        balls[j, 9] = rules.spot_position(balls[j], on[j], table, DEFAULT.ball.R)
        on[j, 9] = True
    hand = ~on[:, 0] | np.asarray(fouled, bool)
    on[hand, 0] = False
    return balls, on, hand


def random_break(rng: np.random.Generator, table: Table, keep=False):
    """Rack, place the cue ball at random behind the head string and break hard.

    Returns (state for the agent, ShotRecord of the break)."""
    state, action = break_setup(rng, table)
    _, rec = play_shot(state, action, table=table, trace=keep)
    res = rec.results
    return break_outcome(state, res.final_xy[0], res.on_table[0], rec.verdict, table), rec


def _dropped(rec) -> list:
    return [b for b, _, _ in rec.results.pocketed(0)]


def play_run(
    agent,
    game: int,
    seed: int,
    noise=None,
    table: Table | None = None,
    keep: bool = False,
    max_shots: int = 40,
    on_shot=None,
) -> GameResult:
    """One game of the protocol for ``agent`` (an Agent instance).

    ``on_shot(state, decision, record)``, if given, sees every shot (self-play collects its
    training tuples this way)."""
    return run_steps(
        play_run_steps(agent, game, seed, noise, table, keep, max_shots, on_shot, direct=True)
    )


def play_runs(
    agent,
    games,
    seed: int,
    noise=None,
    table: Table | None = None,
    side_by_side: int = 16,
    max_shots: int = 40,
    on_shot=None,
    on_game=None,
) -> list:
    """``play_run`` for each game of ``games``, ``side_by_side`` of them at a time with their
    searches' calls merged (``search.run_batch``): [GameResult] in the order of ``games``.
    ``on_shot(game, state, decision, record)`` sees every shot, ``on_game(result)`` every
    finished game. Each decision's time is the wall time over all decisions, the kernels'
    compilation left out (as ``play_run`` leaves it out); the breaks' and the shots' own
    simulations, merged with the searches', stay in."""
    table = table or make_table("9ft")  # one table: games on it share their launches
    t, warm = time.perf_counter(), runtime.compile_seconds()

    def one(g):
        shot = None if on_shot is None else (lambda s, d, r, g=g: on_shot(g, s, d, r))
        result = yield from play_run_steps(agent, g, seed, noise, table, False, max_shots, shot)
        if on_game is not None:
            on_game(result)
        return result

    results = run_batch((one(g) for g in games), window=max(1, int(side_by_side)))
    decisions = sum(len(r.decision_s) for r in results)
    wall = time.perf_counter() - t - (runtime.compile_seconds() - warm)
    per = max(0.0, wall) / decisions if decisions else 0.0
    for r in results:
        r.decision_s = [per] * len(r.decision_s)
    return results


def play_run_steps(
    agent,
    game: int,
    seed: int,
    noise=None,
    table: Table | None = None,
    keep: bool = False,
    max_shots: int = 40,
    on_shot=None,
    direct: bool = False,
):
    """``play_run`` as a generator of the agent's search calls (``Agent.decide_steps``);
    ``direct``: the agent's ``decide`` itself (no calls yielded)."""
    table = table or make_table("9ft")
    _whole(seed, "seed", 0)
    _whole(game, "game", 0)
    _whole(max_shots, "max_shots", 1)
    rng = np.random.default_rng([seed, game])
    state, brk = random_break(rng, table, keep)
    noise_model = noise_or_none(noise)
    out = GameResult(game, 0, False, 0, records=[brk] if keep else [])
    shooter = state.shooter
    for shot in range(max_shots):
        if state.ball_on < 0:
            break
        if state.ball_in_hand or not state.on_table[0]:
            if direct:
                xy = agent.place(state, table, rng)
            else:
                xy = yield from agent.place_steps(state, table, rng)
            state = place_cue_ball(state, xy, table)
        t, warm = time.perf_counter(), runtime.compile_seconds()
        if direct:
            dec = agent.decide(state, table, rng)
        else:
            dec = yield from agent.decide_steps(state, table, rng)
        # Without the kernels' compilation in this decision (a process's first ones pay it).
        out.decision_s.append(time.perf_counter() - t - (runtime.compile_seconds() - warm))
        try:
            nxt, rec = play_shot(
                state,
                dec.action,
                table=table,
                noise=noise_model,
                seed=_shot_seed(seed, game),
                shot_index=shot,
                trace=keep,
            )
        except InputError as e:
            # The state and the action came from the simulator and an agent, not from the
            # user: this is a bug of ours. Say how to replay it rather than blame the input.
            raise RuntimeError(
                f"internal error in game {game} of seed {seed}, shot {shot} "
                f"({type(agent).__name__}): {e}; please report it with these numbers"
            ) from e
        rec.macro = dec.macro
        if on_shot is not None:
            on_shot(state, dec, rec)
        out.shots += 1
        out.truncated += bool(rec.results.truncated[0])
        if keep:
            out.records.append(rec)
        v = rec.verdict
        if v.legal:
            out.pocketed += sum(1 for b in _dropped(rec) if b > 0)
        if v.game_over and v.winner == "shooter":
            out.run_out = True
            break
        if not v.continues or nxt.shooter != shooter:
            break
        state = nxt
    return out


def _whole(x, name: str, least: int) -> None:
    """A game's numbers (seed, game index, counts): whole, at least ``least``, below 2**64."""
    if not is_whole(x) or not least <= x <= SEED_MAX:
        raise ConfigError(f"{name} must be a whole number in [{least}, 2**64), not {x!r}")


def _shot_seed(seed: int, game: int) -> int:
    return (int(seed) * 1_000_003 + int(game)) % (2**63)


def evaluate(
    agent,
    games: int = 200,
    seed: int = 0,
    noise=None,
    table: Table | None = None,
    progress: bool = True,
    agent_name: str | None = None,
    side_by_side: int = 1,
) -> dict:
    """Run the protocol for ``games`` games; returns the JSON-ready summary. ``side_by_side``
    above 1 plays that many games at a time (``play_runs``): the same games."""
    table = table or make_table("9ft")
    _whole(games, "games", 1)
    _whole(seed, "seed", 0)
    _whole(side_by_side, "side_by_side", 1)
    bar = None
    if progress:
        from tqdm import tqdm  # optional heavy dependency: loaded only for a progress bar

        bar = tqdm(total=games, desc=f"eval {agent_name or agent.name}", unit="game", leave=False)
    results = []

    def finished(r):
        results.append(r)
        if bar is not None:
            bar.update(1)
            bar.set_postfix(run_out=f"{sum(x.run_out for x in results) / len(results):.2f}")

    if side_by_side > 1:
        play_runs(agent, range(games), seed, noise, table, side_by_side, on_game=finished)
    else:
        for g in range(games):
            finished(play_run(agent, g, seed, noise, table))
    if bar is not None:
        bar.close()
    hist = np.zeros(10, int)
    for r in results:
        hist[9 if r.run_out else min(r.pocketed, 8)] += 1
    runs = sum(r.run_out for r in results)
    shots = sum(r.shots for r in results)
    truncated = sum(r.truncated for r in results)
    dts = [t for r in results for t in r.decision_s]
    return {
        "agent": agent_name or agent.name,
        "games": games,
        "noise": noise or "none",
        "seed": seed,
        "table": table.name,
        "run_out_rate": runs / games if games else 0.0,
        "run_out_ci95": wilson(runs, games),
        "consecutive_hist": hist.tolist(),
        "shots": shots,
        "truncated_shots": truncated,
        "mean_decision_s": float(np.mean(dts)) if dts else 0.0,
    }


__all__ = [
    "evaluate",
    "play_run",
    "play_runs",
    "play_run_steps",
    "random_break",
    "break_setup",
    "break_outcome",
    "break_setups",
    "break_outcomes",
    "wilson",
    "GameResult",
]
