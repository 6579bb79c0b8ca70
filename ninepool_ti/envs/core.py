"""The run-out protocol over N tables at once (numpy): the engine both Gymnasium classes share.

Every table plays the paper's protocol (``game/runout.py``): a random break, then the agent
shoots until a miss or a foul, with the paper's rewards (1 for the legal 9, 0 for another legal
pot, -1 for a miss or a foul). ``Engine.advance`` moves any subset of the tables on in ONE
``simulate_shots`` launch: the breaks of the tables that start an episode and the agent's shots
of the others, so a vector step costs one launch whatever N.

Fixed here, where the protocol leaves the agent a choice the environment does not offer:
- ball in hand (only after a scratch or a foul on the break) is placed where the built-in
  agents place it (``Agent.place``, batched as ``agents.base.place_many``: a straight-in shot
  on the ball on, else the head spot), before the observation;
- ``action="macro"``: an index the action mask rules out (beyond Omega(s)) is an illegal move,
  as in PettingZoo's board games: no shot is played, reward -1, the episode ends, and
  ``info["illegal_action"]`` says so.

Randomness: an episode is drawn from one integer key (the owner draws it from its
``np_random``): the break from the counter-based hash of ``noise.py`` at index ``key``
(``runout.break_setups``, seed ``runout.BREAK_SEED``), the execution noise of its k-th shot from
the same hash at index ``key * SHOTS_PER_EPISODE + k`` (seed ``NOISE_SEED``). So a table's
episode is the same whether it is stepped alone or among 1,023 others.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace
from typing import Optional

import numpy as np

from ninepool_ti.agents.base import place_many
from ninepool_ti.errors import ConfigError, InputError, NinepoolError, is_whole
from ninepool_ti.game import features, rules
from ninepool_ti.game.omega import difficulties as macro_difficulties
from ninepool_ti.game.omega import macros_batch
from ninepool_ti.game.omega import phis as macro_phis
from ninepool_ti.game.runout import break_outcomes, break_setups
from ninepool_ti.game.search_game import MICRO_HIGH, MICRO_LOW, micros_to_actions
from ninepool_ti.game.state import GameState, free_spot_for_cue
from ninepool_ti.io.render import Canvas, shot_picture
from ninepool_ti.physics.action import (
    FIELDS,
    NOISE_MISCUE_MARGIN,
    THETA_MAX_NOISY,
    V0_MAX,
    inside_miscue,
)
from ninepool_ti.physics.noise import FASTFIZ, NoiseModel, get_noise, noise_or_none
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.shots import real_array, simulate_shots
from ninepool_ti.physics.table import SIZES, Table, make_table

OBSERVATIONS = ("balls", "planes")
ACTIONS = ("shot", "macro")
RENDER_MODES = ("rgb_array", "human")
DEFAULT_MAX_MACROS = 8  # macros offered per state (the planner's default, NineBall)
V0_LOW = 0.01  # m/s: the action Box needs a closed lower bound; the physics takes any V0 > 0
SHOT_LOW = np.array([V0_LOW, 0.0, 0.0, -DEFAULT.miscue_radius, -DEFAULT.miscue_radius])
SHOT_HIGH = np.array([V0_MAX, 360.0, THETA_MAX_NOISY, DEFAULT.miscue_radius, DEFAULT.miscue_radius])
MICRO_FIELDS = ("dpsi", "V0", "theta", "a", "b")
SHOTS_PER_EPISODE = 64  # noise counters per episode (a run has at most 9 shots after the break)
KEY_BITS = 56  # episode keys lie in [0, 2**56), so key * SHOTS_PER_EPISODE fits in 63 bits
NOISE_SEED = 17  # the hash's seed; episodes differ by their counters
RENDER_PX_PER_M = 200.0


@dataclass(frozen=True)
class Options:
    """The environment's options, checked (``parse_options``)."""

    noise: Optional[NoiseModel]  # None: shots are played exactly
    table: Table
    observation: str
    action: str
    max_macros: int
    render_mode: Optional[str]


def _bad(name: str, why: str, value) -> ConfigError:
    return ConfigError(f"NineBallRunOut: option {name} {why}, not {value!r}")


def parse_options(
    noise="fastfiz",
    table="9ft",
    observation="balls",
    action="shot",
    max_macros=DEFAULT_MAX_MACROS,
    render_mode=None,
) -> Options:
    """Check the options; each mistake is a one-line ``ConfigError`` naming the option.

    noise        "fastfiz" (the computer-pool tournaments'), "none", "fastfiz*0.5", a number
                 (a scale of fastfiz; 0 is none), None, or a ``NoiseModel``.
    table        "9ft", "7ft" or a ``Table``.
    observation  "balls" or "planes"; action "shot" or "macro"; max_macros >= 1;
    render_mode  None, "rgb_array" or "human" (a display is needed).
    """
    if isinstance(noise, bool):
        raise _bad("noise", "must be a model name, a scale or None", noise)
    if isinstance(noise, (int, float)):
        if not np.isfinite(noise) or noise < 0:
            raise _bad("noise", "must be a finite scale >= 0 of the fastfiz noise", noise)
        model = FASTFIZ.scaled(float(noise)) if noise > 0 else None
    elif noise is None or isinstance(noise, (str, NoiseModel)):
        try:
            model = noise_or_none(get_noise(noise) if isinstance(noise, NoiseModel) else noise)
        except NinepoolError as e:
            raise ConfigError(f"NineBallRunOut: option noise: {e}") from None
    else:
        raise _bad("noise", "must be a model name, a scale or None", noise)
    if isinstance(table, str):
        if table not in SIZES:
            raise _bad("table", f"must be one of {sorted(SIZES)}", table)
        table = make_table(table)
    elif not isinstance(table, Table):
        raise _bad("table", f"must be one of {sorted(SIZES)} or a Table", table)
    if observation not in OBSERVATIONS:
        raise _bad("observation", f"must be one of {list(OBSERVATIONS)}", observation)
    if action not in ACTIONS:
        raise _bad("action", f"must be one of {list(ACTIONS)}", action)
    if not is_whole(max_macros) or max_macros < 1:
        raise _bad("max_macros", "must be a whole number >= 1", max_macros)
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise _bad("render_mode", f"must be None or one of {list(RENDER_MODES)}", render_mode)
    return Options(model, table, observation, action, int(max_macros), render_mode)


def ball_bounds(table: Table, R: float = DEFAULT.ball.R):
    """(low, high) [2] of a resting ball centre: the nose rectangle and the pocket mouths (a
    ball may rest within a pocket radius plus 2R of a pocket centre, beyond the noses)."""
    pk = table.pockets
    reach = (pk[:, 2] + 2 * R)[:, None]
    low = np.minimum((pk[:, :2] - reach).min(0), 0.0)
    high = np.maximum((pk[:, :2] + reach).max(0), [table.w, table.l])
    return low, high


def _rows(res, idx) -> SimpleNamespace:
    """The arrays ``rules`` reads, for rows ``idx`` of a ShotResults."""
    names = ("first_hit", "pocket", "pocket_time", "cushion_hits", "rail_after_contact")
    return SimpleNamespace(**{k: getattr(res, k)[idx] for k in names})


def float_rows(x, k: int, what: str, fields: str) -> np.ndarray:
    """``x`` as float64 [k, 5] (one table's [5] where k is 1), or an InputError saying what was
    expected: no strings, complex numbers, ragged lists or other shapes (a flat [5 k] is
    refused, not reshaped)."""
    try:
        a = real_array(x)
    except (TypeError, ValueError) as e:
        raise InputError(f"{what} must be numbers {fields}: {e}") from None
    if k == 1 and a.shape == (5,):  # one table's action, as the single env takes it
        a = a[None]
    if a.shape != (k, 5):
        rows = "5 numbers" if k == 1 else f"{k} rows of 5 numbers"
        raise InputError(f"{what} must be {rows} {fields}, got shape {a.shape}")
    return a


def _check_box(a, low, high, fields, where: str):
    bad = ~np.isfinite(a)
    if bad.any():
        r, k = np.argwhere(bad)[0]
        raise InputError(f"{where}{fields[k]} must be a finite number, got {a[r, k]!r}")
    out = (a < low) | (a > high)
    if out.any():
        r, k = np.argwhere(out)[0]
        raise InputError(
            f"{where}{fields[k]} must lie in [{low[k]:g}, {high[k]:g}], got {a[r, k]:g} "
            "(gymnasium.wrappers.ClipAction keeps actions inside the space)"
        )


class Engine:
    """N tables of the run-out protocol; arrays with the table axis first."""

    def __init__(self, n: int, options: Options, trace: bool = False):
        self.n = int(n)
        self.o = options
        self.trace = trace  # keep the last launch's paths (for render; meant for small N)
        m = options.max_macros
        self.balls = np.zeros((n, 10, 2))  # [N, 10, 2] centres (m); off-table rows meaningless
        self.on = np.zeros((n, 10), bool)  # [N, 10]
        self.key = np.zeros(n, np.int64)  # [N] episode key
        self.shots = np.zeros(n, np.int64)  # [N] agent shots played this episode
        self.pocketed = np.zeros(n, np.int64)  # [N] object balls legally pocketed in the run
        self.done = np.ones(n, bool)  # [N] the episode is over (or never started)
        self.illegal = np.zeros(n, bool)  # [N] the last action was ruled out by the mask
        self.macros = [[] for _ in range(n)]  # Omega(s) per table (action="macro")
        self.mask = np.zeros((n, m), np.int8)  # [N, M] 1 where a macro index is offered
        self.macro_phi = np.zeros((n, m))  # [N, M] aim of each offered macro (deg)
        self.macro_difficulty = np.zeros((n, m))  # [N, M] its difficulty (lower is easier)
        self.last = [None] * n  # per table: (balls before, on before, results, row, title)
        if options.observation == "balls":
            self.obs = np.zeros((n, 10, 3), np.float32)
        else:
            self.obs = np.zeros((n, features.N_PLANES, features.H, features.W), np.float32)

    # ----- actions --------------------------------------------------------------------------
    def shots_for(self, rows, actions):
        """(shots [k, 5], legal [k]) for the agent's ``actions`` on tables ``rows`` [k]."""
        k = len(rows)
        if self.o.action == "shot":
            a = float_rows(actions, k, "action", "(V0, phi, theta, a, b)")
            _check_box(a, SHOT_LOW, SHOT_HIGH, FIELDS, "action ")
            a = a.copy()
            inside_miscue(a[:, 3:5], DEFAULT.miscue_radius, NOISE_MISCUE_MARGIN)
            return a, np.ones(k, bool)
        if not isinstance(actions, dict) or set(actions) != {"macro", "micro"}:
            raise InputError('a macro action is {"macro": index, "micro": [5 numbers]}')
        idx = np.asarray(actions["macro"])
        if k == 1 and idx.shape == ():  # one table's action, as the single env takes it
            idx = idx[None]
        if idx.shape != (k,):
            raise InputError(f"action macro must be {k} whole number(s), got shape {idx.shape}")
        if not np.issubdtype(idx.dtype, np.integer):
            raise InputError(f"action macro must be a whole number, got {idx.dtype}")
        if ((idx < 0) | (idx >= self.o.max_macros)).any():
            bad = int(idx[(idx < 0) | (idx >= self.o.max_macros)][0])
            raise InputError(f"action macro must lie in 0..{self.o.max_macros - 1}, got {bad}")
        micro = float_rows(actions["micro"], k, "action micro", "(dpsi, V0, theta, a, b)")
        _check_box(micro, MICRO_LOW, MICRO_HIGH, MICRO_FIELDS, "action micro.")
        legal = np.array([i < len(self.macros[r]) for r, i in zip(rows, idx.tolist())], bool)
        shots = np.zeros((k, 5))
        if legal.any():
            chosen = [self.macros[r][i] for r, i, ok in zip(rows, idx.tolist(), legal) if ok]
            shots[legal] = micros_to_actions(chosen, micro[legal])
        return shots, legal

    # ----- one launch -----------------------------------------------------------------------
    def advance(self, starts, keys, rows, actions) -> tuple:
        """Start new episodes on tables ``starts`` (episode keys ``keys``) and play ``actions``
        on tables ``rows``, in one ``simulate_shots`` launch. Returns (rewards [k],
        terminated [k]) of the ``rows``."""
        starts = np.asarray(starts, dtype=np.int64).reshape(-1)
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        if self.done[rows].any():
            r = int(rows[self.done[rows]][0])
            raise InputError(f"table {r}: the episode is over; reset it before stepping")
        shots, legal = self.shots_for(rows, actions) if len(rows) else (np.zeros((0, 5)), [])
        legal = np.asarray(legal, bool)
        played = rows[legal]
        if self.o.noise is not None and len(played):
            idx = self.key[played] * SHOTS_PER_EPISODE + self.shots[played]
            shots[legal] = self.o.noise.apply(shots[legal], seed=NOISE_SEED, shot_index=idx)
        keys = np.asarray(keys, dtype=np.int64).reshape(-1)
        self.key[starts] = keys
        nb = len(starts)
        if nb:
            rack, rack_on, break_acts = break_setups(keys.tolist(), self.o.table)
            balls = np.concatenate([rack, self.balls[played]])
            on = np.concatenate([rack_on, self.on[played]])
            acts = np.concatenate([break_acts, shots[legal]])
        else:  # no breaks to set up (a single env's every step but its resets)
            balls, on, acts = self.balls[played], self.on[played], shots[legal]
        res = None
        if len(acts):
            res = simulate_shots(
                balls, on, acts, table=self.o.table, trace=self.trace, validate_input=False
            )
        rewards = np.full(len(rows), -1.0)
        terminated = np.ones(len(rows), bool)
        if nb:
            self._finish_breaks(starts, rack_on, res)
        if len(played):
            rw, cont = self._finish_shots(played, res, nb, on[nb:])
            rewards[legal], terminated[legal] = rw, ~cont
        self.illegal[rows] = ~legal
        self.done[rows[~legal]] = True
        if self.trace and res is not None:
            self._keep_last(starts, played, balls, on, res, rewards[legal])
        self._observe(np.concatenate([starts, rows]))
        return rewards, terminated

    def _finish_breaks(self, starts, rack_on, res):
        fouled = rules.break_fouls_batch(_rows(res, slice(0, len(starts))), rack_on)
        balls, on, hand = break_outcomes(
            res.final_xy[: len(starts)], res.on_table[: len(starts)], fouled, self.o.table
        )
        self.balls[starts], self.on[starts] = balls, on
        # Ball in hand: the built-in agents' straight-in spot (Agent.place, batched).
        if hand.any():
            rows = starts[hand]
            xy, found = place_many(self.balls[rows], self.on[rows], self.o.table)
            for k in np.nonzero(~found)[0].tolist():
                state = GameState(balls[hand][k], on[hand][k], is_break=False, ball_in_hand=True)
                xy[k] = free_spot_for_cue(state, self.o.table)
            self.balls[rows, 0] = xy
            self.on[rows, 0] = True
        self.shots[starts] = 0
        self.pocketed[starts] = 0
        self.done[starts] = False
        self.illegal[starts] = False

    def _finish_shots(self, played, res, nb, on_before):
        sel = slice(nb, nb + len(played))
        rewards, continues = rules.rewards_batch(_rows(res, sel), on_before)
        dropped = (res.pocket[sel, 1:] >= 0).sum(1)
        self.pocketed[played] += np.where(rewards >= 0, dropped, 0)
        self.balls[played] = res.final_xy[sel]
        self.on[played] = res.on_table[sel]
        self.shots[played] += 1
        self.done[played] = ~continues
        return rewards, continues

    def _keep_last(self, starts, played, balls, on, res, rewards):
        for j, r in enumerate(list(starts) + list(played)):
            if j < len(starts):
                title = "break"
            else:
                k = j - len(starts)
                words = {1.0: "the 9: run out", 0.0: "a legal pot"}.get(rewards[k], "miss or foul")
                title = f"shot {self.shots[r]}: {words} (reward {rewards[k]:+.0f})"
            self.last[r] = (balls[j : j + 1], on[j : j + 1], res, j, title)

    # ----- what the agent sees --------------------------------------------------------------
    def _observe(self, rows):
        rows = np.unique(rows)
        if not len(rows):
            return
        on = self.on[rows]
        if self.o.observation == "balls":
            o = self.obs[rows]
            o[..., :2] = np.where(on[..., None], self.balls[rows], 0.0)
            o[..., 2] = on
            self.obs[rows] = o
        elif len(rows) == self.n:  # every table (rows are unique): drawn in place
            features.state_planes(self.balls, on, self.o.table, out=self.obs)
        else:
            self.obs[rows] = features.state_planes(self.balls[rows], on, self.o.table)
        if self.o.action != "macro":
            return
        live = rows[~self.done[rows]]
        for r in rows[self.done[rows]].tolist():
            self.macros[r] = []
        if len(live):
            # Lazy: a table's Macro objects are built only when its action picks one.
            om = macros_batch(
                self.balls[live],
                self.on[live],
                self.o.table,
                max_per_state=self.o.max_macros,
                lazy=True,
            )
            for r, ms in zip(live.tolist(), om):
                self.macros[r] = ms
        self.mask[rows] = 0
        self.macro_phi[rows] = 0.0
        self.macro_difficulty[rows] = 0.0
        for r in rows.tolist():
            ms = self.macros[r]
            k = len(ms)
            if k:
                self.mask[r, :k] = 1
                self.macro_phi[r, :k] = macro_phis(ms)
                self.macro_difficulty[r, :k] = macro_difficulties(ms)

    def info(self, rows=None) -> dict:
        """Batched info arrays of tables ``rows`` (all by default)."""
        rows = slice(None) if rows is None else rows
        out = {"pocketed": self.pocketed[rows].copy()}
        if self.o.action == "macro":
            out["action_mask"] = self.mask[rows].copy()
            out["macro_phi"] = self.macro_phi[rows].copy()
            out["macro_difficulty"] = self.macro_difficulty[rows].copy()
            out["illegal_action"] = self.illegal[rows].copy()
        return out

    def picture(self, r: int) -> np.ndarray:
        """RGB uint8 [H, W, 3] of table ``r``: the last shot (start faint, paths, rest) when it
        was traced, else the balls as they lie."""
        last = self.last[r]
        if last is not None:
            balls, on, res, j, title = last
            sub = SimpleNamespace(
                trace=_trace_row(res.trace, j),
                params=res.params,
                table=res.table,
                final_xy=res.final_xy[j : j + 1],
                on_table=res.on_table[j : j + 1],
            )
            c = shot_picture(balls, on, sub, 0, title, RENDER_PX_PER_M)
            c.balls(self.balls[r], self.on[r])  # the cue ball placed after a break, a spot
        else:
            c = Canvas(self.o.table, RENDER_PX_PER_M, header_rows=2)
            c.balls(self.balls[r], self.on[r])
        return np.ascontiguousarray(c.img[..., ::-1])


def _trace_row(trace, j):
    return SimpleNamespace(
        times=trace.times[j : j + 1],
        states=trace.states[j : j + 1],
        events=trace.events[j : j + 1],
        length=trace.length[j : j + 1],
        overflow=trace.overflow[j : j + 1],
    )
