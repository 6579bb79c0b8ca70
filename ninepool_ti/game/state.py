"""The nine-ball game: rack, break, turns, fouls, ball in hand, push-out (numpy state).

A ``GameState`` is a plain record; ``play_shot`` simulates one shot with ``simulate_shots``,
judges it with ``rules.judge`` and returns the next state. Rules are WPA nine-ball
(``rules.py``); the state machine here only applies the verdicts.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ninepool_ti.errors import InputError
from ninepool_ti.game import rules
from ninepool_ti.game.racks import rack_nine
from ninepool_ti.game.rules import ball_on
from ninepool_ti.physics.noise import get_noise
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.shots import simulate_shots
from ninepool_ti.physics.table import Table, make_table


@dataclass
class GameState:
    """Where a game stands before a shot."""

    balls: np.ndarray  # [10, 2] centres (m); rows of pocketed balls are meaningless
    on_table: np.ndarray  # [10] bool
    shooter: int = 0  # 0 or 1
    fouls: tuple = (0, 0)  # consecutive fouls of each player
    is_break: bool = True
    push_out_allowed: bool = False  # the shot right after the break
    ball_in_hand: bool = False  # the shooter may place the cue ball (anywhere)
    over: bool = False
    winner: int | None = None
    shot_number: int = 0

    @property
    def ball_on(self) -> int:
        """The lowest-numbered object ball on the table (-1 if none)."""
        return int(ball_on(self.on_table))

    def copy(self) -> "GameState":
        return replace(self, balls=self.balls.copy(), on_table=self.on_table.copy())


@dataclass
class ShotRecord:
    """What happened on one shot of a game (for replays and statistics)."""

    before: GameState
    action: np.ndarray  # [5] the action executed (after noise)
    verdict: rules.Verdict
    reward: float
    results: object = field(repr=False)  # ShotResults of this one shot (with trace if asked)
    macro: object = None


def new_game(rng: np.random.Generator, table: Table | None = None) -> GameState:
    """A fresh rack with the cue ball in hand behind the head string for the break."""
    table = table or make_table("9ft")
    balls = rack_nine(rng, table)
    return GameState(balls=balls, on_table=np.ones(10, bool), ball_in_hand=True)


def place_cue_ball(state: GameState, xy, table: Table | None = None) -> GameState:
    """Ball in hand: put the cue ball at xy (checked; behind the head string on the break)."""
    table = table or make_table("9ft")
    ok, why = rules.valid_placement(
        np.asarray(xy, float),
        state.balls,
        state.on_table,
        table,
        DEFAULT.ball.R,
        behind_head_string=state.is_break,
    )
    if not ok:
        raise InputError(f"cannot place the cue ball at {list(xy)}: {why}", field="cue_ball")
    s = state.copy()
    s.balls[0] = xy
    s.on_table[0] = True
    s.ball_in_hand = False
    return s


def free_spot_for_cue(state: GameState, table: Table, rng=None, behind_head_string=False):
    """A valid cue-ball placement: the head spot if free, else the nearest free grid point."""
    R = DEFAULT.ball.R
    cands = [table.head_spot]
    ys = np.linspace(2 * R, (table.head_string if behind_head_string else table.l) - 2 * R, 40)
    xs = np.linspace(2 * R, table.w - 2 * R, 20)
    grid = np.array([(x, y) for y in ys for x in xs])
    order = np.argsort(np.linalg.norm(grid - table.head_spot, axis=1))
    cands += list(grid[order])
    for c in cands:
        if rules.valid_placement(
            c, state.balls, state.on_table, table, R, behind_head_string=behind_head_string
        )[0]:
            return np.asarray(c, float)
    raise InputError("no free spot for the cue ball")


def play_shot(
    state: GameState,
    action,
    *,
    table: Table | None = None,
    noise=None,
    seed=0,
    shot_index=0,
    push_out=False,
    trace=False,
    params=None,
):
    """Simulate ``action`` [5] from ``state`` and apply the rules.

    Returns (next_state, ShotRecord). The cue ball must be on the table (place it first when
    ``state.ball_in_hand``). ``noise`` perturbs the action reproducibly from (seed, shot_index).
    """
    table = table or make_table("9ft")
    if state.over:
        raise InputError("the game is over")
    if state.ball_in_hand or not state.on_table[0]:
        raise InputError("ball in hand: place the cue ball first (place_cue_ball)")
    action = np.asarray(action, dtype=np.float64).reshape(1, 5)
    if noise is not None:
        action = get_noise(noise).apply(action, seed=seed, shot_index=np.array([shot_index]))
    res = simulate_shots(
        state.balls[None], state.on_table[None], action, table=table, trace=trace, params=params
    )
    summary = rules.summaries_from_results(res, state.on_table[None])[0]
    ctx = rules.ShotContext(
        is_break=state.is_break,
        push_out=push_out,
        push_out_allowed=state.push_out_allowed,
        fouls_in_a_row=state.fouls[state.shooter],
    )
    verdict = rules.judge(summary, ctx)
    nxt = apply_verdict(state, res.final_xy[0], res.on_table[0], verdict, table)
    rec = ShotRecord(state, action[0], verdict, rules.reward(verdict), res)
    return nxt, rec


def apply_verdict(state: GameState, balls, on_table, verdict, table: Table) -> GameState:
    """The state after a judged shot: spot the 9, pass the turn, count fouls, ball in hand."""
    s = GameState(
        balls=np.array(balls, float),
        on_table=np.array(on_table, bool),
        shooter=state.shooter,
        fouls=tuple(state.fouls),
        is_break=False,
        push_out_allowed=state.is_break,
        shot_number=state.shot_number + 1,
    )
    if verdict.spot_nine:
        s.balls[9] = rules.spot_position(s.balls, s.on_table, table, DEFAULT.ball.R)
        s.on_table[9] = True
    fouls = list(s.fouls)
    fouls[state.shooter] = fouls[state.shooter] + 1 if verdict.foul else 0
    s.fouls = tuple(fouls)
    if verdict.game_over:
        s.over = True
        s.winner = state.shooter if verdict.winner == "shooter" else 1 - state.shooter
        return s
    if not verdict.continues:
        s.shooter = 1 - state.shooter
    s.ball_in_hand = bool(verdict.ball_in_hand) or not s.on_table[0]
    if s.ball_in_hand:
        s.on_table[0] = False
    return s
