"""World Pool-Billiard Association nine-ball rules as pure functions (numpy only, no Taichi).

A shot is judged from a :class:`ShotSummary` (what happened) and a :class:`ShotContext` (where
in the game it was played); :func:`judge` returns a :class:`Verdict` (foul, who plays next, end
of game, ball in hand, re-spotting the 9). :func:`reward` maps a verdict to the reward used in
"Macro and Micro RL for nine-ball pool". :func:`spot_position` and :func:`valid_placement` are
the geometric helpers for re-spotting the 9 and for ball-in-hand placement.

Rule numbers cite the WPA "Rules of Play" (World Standardized Rules): general rules 1.4
Spotting Balls and 1.5 Cue Ball in Hand; nine-ball 2.3 Legal Break Shot, 2.4 Second Shot of the
Rack - Push Out, 2.5 Continuing Play, 2.6 Spotting Balls, 2.7 Standard Fouls; standard fouls 6.1
Cue Ball Scratch or off the Table, 6.2 Wrong Ball First, 6.3 No Rail after Contact, 6.14 Three
Consecutive Fouls (a serious foul: loss of the rack in nine-ball).

Modelled simplifications (the simulator cannot see the rest): only the table-observable fouls
are judged (6.1-6.3 and the break requirements); balls driven off the table, touched balls,
double hits, the three-foul warning (assumed given) and the incoming player's option after a
push-out (2.4: they may hand the shot back) are outside this module.

Foul priority: when several fouls happen on one shot the reported ``foul`` is the first of

    scratch > no_contact > wrong_ball_first > no_rail        (ordinary shots)
    scratch > illegal_break                                  (the break)

WPA section 6 enforces only the most serious foul of a shot; these four all carry the same
standard-foul penalty (2.7), so only the label depends on the order.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence, Union

import numpy as np

from ninepool_ti.errors import InputError
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.table import Table

NINE = 9
CUE = 0
FOULS = ("no_contact", "wrong_ball_first", "no_rail", "scratch", "illegal_break")
BREAK_RAILS = 4  # WPA 2.3: at least four object balls to one or more rails if none is pocketed
TOL = 1e-9  # m: touching balls (distance 2R up to rounding) do not overlap


# ----- data ------------------------------------------------------------------------------
@dataclass(frozen=True)
class ShotSummary:
    """What a shot did, in ball numbers (0 = cue ball, 1..9 object balls).

    ``first_hit``: object ball the cue ball touched first (-1: none). ``pocketed``: balls that
    dropped on this shot (0 for a scratch). ``object_balls_to_rail``: distinct object balls
    that touched a cushion. ``rail_after_contact``: some ball (cue ball included) touched a
    cushion after the first contact. ``lowest_on``: lowest object ball on the table before the
    shot.
    """

    first_hit: int
    pocketed: tuple = ()
    object_balls_to_rail: int = 0
    rail_after_contact: bool = False
    lowest_on: int = 1

    def __post_init__(self):
        try:
            pocketed = tuple(int(b) for b in self.pocketed)
        except (TypeError, ValueError):
            raise InputError("pocketed must be ball numbers 0..9", field="pocketed") from None
        if any(b < 0 or b > 9 for b in pocketed) or len(set(pocketed)) != len(pocketed):
            raise InputError(
                f"pocketed must be distinct ball numbers 0..9, got {pocketed}", field="pocketed"
            )
        first_hit = int(self.first_hit)
        if first_hit != -1 and not 1 <= first_hit <= 9:
            raise InputError(
                f"first_hit must be -1 or an object ball 1..9, got {first_hit}", field="first_hit"
            )
        lowest_on = int(self.lowest_on)
        if not 1 <= lowest_on <= 9:
            raise InputError(f"lowest_on must be 1..9, got {lowest_on}", field="lowest_on")
        n_rail = int(self.object_balls_to_rail)
        if not 0 <= n_rail <= 9:
            raise InputError(
                f"object_balls_to_rail must be 0..9, got {n_rail}", field="object_balls_to_rail"
            )
        object.__setattr__(self, "pocketed", pocketed)
        object.__setattr__(self, "first_hit", first_hit)
        object.__setattr__(self, "lowest_on", lowest_on)
        object.__setattr__(self, "object_balls_to_rail", n_rail)
        object.__setattr__(self, "rail_after_contact", bool(self.rail_after_contact))

    @property
    def scratch(self) -> bool:
        return CUE in self.pocketed

    @property
    def object_pocketed(self) -> tuple:
        return tuple(b for b in self.pocketed if b != CUE)


def ball_on(on_table: np.ndarray) -> np.ndarray:
    """The ball on: the lowest-numbered object ball on the table, -1 where none is.
    ``on_table`` [..., 10] -> int array [...] (a 0-d array for one state)."""
    on = np.asarray(on_table)[..., 1:]
    has = on.any(-1)
    return np.where(has, np.argmax(on, -1) + 1, -1)


@dataclass(frozen=True)
class ShotContext:
    """Where the shot sits in the game.

    ``push_out``: the shooter declared a push-out (WPA 2.4), only allowed on the shot right
    after a legal break (``push_out_allowed``). ``fouls_in_a_row``: the shooter's consecutive
    fouls in this game before this shot (0..2; WPA 6.14).
    """

    is_break: bool = False
    push_out: bool = False
    push_out_allowed: bool = False
    fouls_in_a_row: int = 0

    def __post_init__(self):
        if self.push_out and self.is_break:
            raise InputError("a push-out cannot be declared on the break", field="push_out")
        if self.push_out and not self.push_out_allowed:
            raise InputError(
                "a push-out is only allowed on the shot right after a legal break (WPA 2.4)",
                field="push_out",
            )
        if not 0 <= int(self.fouls_in_a_row) <= 2:
            raise InputError(
                f"fouls_in_a_row must be 0, 1 or 2 (a third foul ends the game), "
                f"got {self.fouls_in_a_row}",
                field="fouls_in_a_row",
            )


@dataclass(frozen=True)
class Verdict:
    """The referee's call on one shot.

    ``continues``: the shooter plays the next shot. ``ball_in_hand``: the incoming player gets
    cue ball in hand anywhere (WPA 1.5, 2.7). ``spot_nine``: the 9 goes back on the table (WPA
    2.6, placed by :func:`spot_position`). When a shot ends the game nothing carries over:
    ``continues``, ``ball_in_hand`` and ``spot_nine`` are all False.
    """

    legal: bool
    foul: Optional[str] = None
    continues: bool = False
    game_over: bool = False
    winner: Optional[str] = None  # "shooter", "opponent" or None
    ball_in_hand: bool = False
    spot_nine: bool = False

    def to_dict(self) -> dict:
        return {
            "legal": bool(self.legal),
            "foul": self.foul,
            "continues": bool(self.continues),
            "game_over": bool(self.game_over),
            "winner": self.winner,
            "ball_in_hand": bool(self.ball_in_hand),
            "spot_nine": bool(self.spot_nine),
        }


# ----- judging ---------------------------------------------------------------------------
def _foul_verdict(foul: str, s: ShotSummary, ctx: ShotContext) -> Verdict:
    # WPA 6.14: the third consecutive foul in one game is a serious foul and loses it.
    if ctx.fouls_in_a_row >= 2:
        return Verdict(legal=False, foul=foul, game_over=True, winner="opponent")
    # WPA 2.7: the turn passes with cue ball in hand; 2.6: a 9 pocketed on a foul is spotted,
    # the other object balls stay down.
    return Verdict(legal=False, foul=foul, ball_in_hand=True, spot_nine=NINE in s.pocketed)


def _legal_verdict(s: ShotSummary) -> Verdict:
    pots = s.object_pocketed
    if NINE in pots:
        # WPA 2.5: legally pocketing the 9 on any shot but a push-out wins (early 9 and
        # combinations included, whatever else dropped).
        return Verdict(legal=True, game_over=True, winner="shooter")
    # WPA 2.5: a legal pot keeps the shooter at the table; otherwise the turn passes and the
    # incoming player plays the balls where they lie.
    return Verdict(legal=True, continues=bool(pots))


def _break_foul(s: ShotSummary) -> Optional[str]:
    if s.scratch:
        return "scratch"  # WPA 6.1
    # WPA 2.3 with 6.2: the 1 (the lowest ball in the rack) must be struck first, then an
    # object ball must drop or at least four object balls must reach a rail.
    if s.first_hit != s.lowest_on:
        return "illegal_break"
    if not s.object_pocketed and s.object_balls_to_rail < BREAK_RAILS:
        return "illegal_break"
    return None


def _shot_foul(s: ShotSummary) -> Optional[str]:
    if s.scratch:
        return "scratch"  # WPA 6.1
    if s.first_hit == -1:
        return "no_contact"  # WPA 6.2: no ball struck at all
    if s.first_hit != s.lowest_on:
        return "wrong_ball_first"  # WPA 6.2
    if not s.object_pocketed and not s.rail_after_contact:
        return "no_rail"  # WPA 6.3: no object ball pocketed and no ball to a rail after contact
    return None


def judge(summary: ShotSummary, ctx: Optional[ShotContext] = None) -> Verdict:
    """The verdict on one shot under WPA nine-ball rules (see the module docstring)."""
    ctx = ShotContext() if ctx is None else ctx
    s = summary
    if ctx.is_break:
        foul = _break_foul(s)
    elif ctx.push_out:
        # WPA 2.4: on a push-out 6.2 (wrong ball first) and 6.3 (no rail) are suspended; a
        # scratch is still a foul.
        foul = "scratch" if s.scratch else None
    else:
        foul = _shot_foul(s)
    if foul is not None:
        return _foul_verdict(foul, s, ctx)
    if ctx.push_out:
        # WPA 2.4: the opponent decides who plays next (modelled as the turn passing); 2.6: a 9
        # pocketed on a push-out is spotted, other pocketed balls stay down.
        return Verdict(legal=True, spot_nine=NINE in s.pocketed)
    # WPA 2.3 / 2.5: a legal break is judged like any legal shot (a 9 on the break wins, a pot
    # continues, four balls to the rail without a pot ends the turn).
    return _legal_verdict(s)


def reward(verdict: Verdict) -> float:
    """1 for a win by the shooter (a legal 9), 0 for a legal pot that continues, -1 otherwise
    (miss, push-out, foul or loss), as in "Macro and Micro RL for nine-ball pool"."""
    if verdict.game_over and verdict.winner == "shooter":
        return 1.0
    if verdict.legal and verdict.continues:
        return 0.0
    return -1.0


# ----- from simulator results ------------------------------------------------------------
def _batch(results, on_table_before, names) -> tuple:
    """(first_hit [N], lowest object ball on before each shot [N], the ``names`` arrays of
    ``results`` [N, 10]), each checked: shapes agree and every shot had an object ball on."""
    first_hit = np.asarray(results.first_hit).astype(np.int64).reshape(-1)
    n = first_hit.shape[0]
    on = np.asarray(on_table_before)
    if on.shape != (n, 10):
        raise InputError(
            f"on_table_before must have shape ({n}, 10), got {on.shape}", field="on_table_before"
        )
    arrays = tuple(np.asarray(getattr(results, name)) for name in names)
    for name, a in zip(names, arrays):
        if a.shape != (n, 10):
            raise InputError(f"results.{name} must have shape ({n}, 10), got {a.shape}")
    obj_on = on[:, 1:].astype(bool)
    has_obj = obj_on.any(axis=1)
    if not has_obj.all():
        bad = int(np.nonzero(~has_obj)[0][0])
        raise InputError(
            "no object ball on the table before the shot", shot_id=bad, field="on_table_before"
        )
    return first_hit, obj_on.argmax(axis=1) + 1, arrays


def summaries_from_results(results, on_table_before) -> list:
    """One :class:`ShotSummary` per shot of a ``ShotResults`` (or any object with the same
    numpy arrays: ``first_hit``, ``pocket``, ``pocket_time``, ``cushion_hits``,
    ``rail_after_contact``). ``on_table_before`` [N, 10] says which balls were on the table
    before each shot; pocketed balls are listed in the order they dropped."""
    first_hit, lowest, (pocket, cushion, rac) = _batch(
        results, on_table_before, ("pocket", "cushion_hits", "rail_after_contact")
    )
    n = first_hit.shape[0]
    pocket_time = np.asarray(results.pocket_time, dtype=np.float64)
    # Same definitions as ShotResults.object_balls_to_rail and .any_rail_after_contact.
    n_rail = (cushion[:, 1:] > 0).sum(axis=1)
    any_rac = (rac > 0).any(axis=1)
    dropped = pocket >= 0
    out = []
    for k in range(n):
        idx = np.nonzero(dropped[k])[0]
        idx = idx[np.argsort(pocket_time[k, idx], kind="stable")]
        out.append(
            ShotSummary(
                first_hit=int(first_hit[k]),
                pocketed=tuple(int(b) for b in idx),
                object_balls_to_rail=int(n_rail[k]),
                rail_after_contact=bool(any_rac[k]),
                lowest_on=int(lowest[k]),
            )
        )
    return out


def judge_batch(
    results,
    on_table_before,
    contexts: Union[ShotContext, Sequence[ShotContext], None] = None,
) -> list:
    """Verdicts for every shot of ``results``; ``contexts`` is one context for all shots or
    one per shot (None: ordinary shots)."""
    summaries = summaries_from_results(results, on_table_before)
    if contexts is None or isinstance(contexts, ShotContext):
        contexts = [contexts or ShotContext()] * len(summaries)
    contexts = list(contexts)
    if len(contexts) != len(summaries):
        raise InputError(
            f"got {len(contexts)} contexts for {len(summaries)} shots", field="contexts"
        )
    return [judge(s, c) for s, c in zip(summaries, contexts)]


def rewards_batch(results, on_table_before) -> tuple:
    """``(rewards [N], continues [N])`` of N ordinary shots (not a break, not a push-out),
    vectorised: what ``reward(judge(...))`` and ``judge(...).continues`` give shot by shot,
    without building a summary or verdict per shot (the search judges every trial outcome).

    A shot is a foul (reward -1) under WPA 6.1 (scratch), 6.2 (no contact, or the lowest ball
    not hit first) or 6.3 (nothing pocketed and no rail after contact); a legal shot wins (1)
    if the 9 dropped (2.5), continues (0) if another object ball did, else ends the turn (-1).
    The consecutive-foul count does not change either output (a foul is -1 and ends the turn).
    ``on_table_before`` [N, 10] must hold an object ball in every row.
    """
    first_hit, lowest, (pocket, rac) = _batch(
        results, on_table_before, ("pocket", "rail_after_contact")
    )
    dropped = pocket >= 0
    any_obj = dropped[:, 1:].any(axis=1)
    foul = (
        dropped[:, CUE]
        | (first_hit != lowest)  # covers no contact (-1) too
        | (~any_obj & ~(rac > 0).any(axis=1))
    )
    win = ~foul & dropped[:, NINE]
    continues = ~foul & ~win & any_obj
    rewards = np.where(win, 1.0, np.where(continues, 0.0, -1.0))
    return rewards, continues


def break_fouls_batch(results, on_table_before) -> np.ndarray:
    """[N] bool: which of N breaks are fouls (``judge(..., ShotContext(is_break=True))``
    gives a foul, so the incoming player has cue ball in hand), vectorised: a scratch (WPA
    6.1), the lowest ball not struck first, or no object ball pocketed and fewer than
    ``BREAK_RAILS`` object balls to a rail (2.3)."""
    first_hit, lowest, (pocket, cushion) = _batch(
        results, on_table_before, ("pocket", "cushion_hits")
    )
    dropped = pocket >= 0
    n_rail = (cushion[:, 1:] > 0).sum(axis=1)
    return (
        dropped[:, CUE]
        | (first_hit != lowest)
        | (~dropped[:, 1:].any(axis=1) & (n_rail < BREAK_RAILS))
    )


# ----- geometry --------------------------------------------------------------------------
def _others(balls, on_table, skip=None):
    balls = np.asarray(balls, dtype=np.float64)
    on = np.asarray(on_table, dtype=bool)
    if balls.shape != (10, 2) or on.shape != (10,):
        raise InputError(
            f"balls must be [10, 2] and on_table [10], got {balls.shape} and {on.shape}",
            field="balls",
        )
    keep = on.copy()
    if skip is not None:
        keep[skip] = False
    return balls[keep], np.nonzero(keep)[0]


def _free(p: np.ndarray, others: np.ndarray, R: float) -> bool:
    """No ball of ``others`` overlaps a ball centred at ``p`` (touching is fine)."""
    return not bool((np.linalg.norm(others - p, axis=1) < 2.0 * R - TOL).any())


def spot_position(balls, on_table, table: Table, R: float = DEFAULT.ball.R) -> np.ndarray:
    """Where a spotted ball goes (WPA 1.4): the foot spot if free, else the nearest free point
    on the long string (x = w/2) behind it (toward the foot rail, y increasing), else the
    nearest free point in front of it. Free: on the cloth and overlapping no ball that is on the
    table (touching allowed). ``on_table`` must not include the ball being spotted.

    Exact: along the string each ball within 2R of it blocks an open interval of y, so the
    nearest free point is the foot spot or an end of one of those intervals.
    """
    others, _ = _others(balls, on_table)
    x0 = table.w / 2.0
    y0 = float(table.foot_spot[1])
    dx = others[:, 0] - x0
    near = np.abs(dx) < 2.0 * R
    half = np.sqrt(np.maximum(4.0 * R * R - dx[near] ** 2, 0.0))
    by = others[near, 1]

    def ok(y):
        p = np.array([x0, y])
        return _free(p, others, R) and bool(table.on_cloth(p[None], R)[0])

    behind = sorted({y0} | {float(v) for v in by + half if v > y0})
    for y in behind:
        if ok(y):
            return np.array([x0, y])
    front = sorted({float(v) for v in by - half if v < y0}, reverse=True)
    for y in front:
        if ok(y):
            return np.array([x0, y])
    raise InputError("no free point on the long string to spot a ball", field="balls")


def valid_placement(
    xy,
    balls,
    on_table,
    table: Table,
    R: float = DEFAULT.ball.R,
    behind_head_string: bool = False,
) -> tuple:
    """Can the cue ball be placed at ``xy`` with ball in hand (WPA 1.5)? Returns
    ``(ok, reason)``: on the cloth, overlapping no object ball on the table (touching allowed;
    the cue ball's own entry, index 0, is ignored) and, when ``behind_head_string`` (the
    break), with its centre at y <= l/4. ``reason`` is "ok" or what is wrong."""
    p = np.asarray(xy, dtype=np.float64)
    if p.shape != (2,):
        raise InputError(f"xy must be a pair (x, y), got shape {p.shape}", field="xy")
    if not np.isfinite(p).all():
        raise InputError(f"xy must be finite, got {p.tolist()}", field="xy")
    others, ids = _others(balls, on_table, skip=CUE)
    if not bool(table.on_cloth(p[None], R)[0]):
        return False, "off the cloth"
    if behind_head_string and p[1] > table.head_string + TOL:
        return False, "not behind the head string"
    if len(others):
        d = np.linalg.norm(others - p, axis=1)
        hit = np.nonzero(d < 2.0 * R - TOL)[0]
        if len(hit):
            return False, f"overlaps ball {int(ids[hit[0]])}"
    return True, "ok"


__all__ = [
    "FOULS",
    "ShotSummary",
    "ShotContext",
    "Verdict",
    "judge",
    "judge_batch",
    "reward",
    "rewards_batch",
    "summaries_from_results",
    "spot_position",
    "valid_placement",
]
