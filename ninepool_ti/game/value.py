"""The run-out value V(s): how likely a player is to run the rack out from a position, learned
from the outcomes of its own games under execution noise.

The search values a trial by r + gamma * max_A Q(s', A) (``search``). With the heuristic Q
(``game.heuristics``: 2 P(pot) - 1 of each macro) that is the chance of potting the next
shot: a horizon of two shots. ``RunOutValue`` looks further: V(s) is the probability of
running out from s, a logistic model over a few features of the position (``FEATURES``:
the heuristic pot chances of its best macros, by kind, the balls left, the cue ball's
distance to the ball on, how clustered the balls are), fitted (``fit``) to positions of many
games, each labelled by whether its game ran out (``collect``; ``ninepool fit-value``).
``ValueEvaluator`` puts it into the search: a state's Q is its base evaluator's, shifted so
that its best macro is worth 2 V(s) - 1, the reward scale (+1 a run-out, -1 a miss), so a
trial that pots is worth gamma (2 V(s') - 1) and the search weighs the pot against the
position it leaves as the run-out rate does. The order of the macros within a state stays
the base's.

The fitted model that ships (``DEFAULT``, ``runout``) is three rounds of policy iteration
under fastfiz noise: a model fitted to games of ``mcts``, one fitted to games of ``mcts``
with that model, then one fitted to games of ``rl`` (the shipped weights) with the second;
its provenance, the earlier rounds included, is in the file. Fit another::

    ninepool fit-value --agent mcts --games 6000 --seed 5001 --out v1.json
    ninepool fit-value --agent mcts:value=v1.json --games 6000 --seed 5002 --out v2.json
    ninepool fit-value --agent rl:value=v2.json --games 6000 --seed 5003 --out v3.json
"""

from __future__ import annotations

import json
import os

import numpy as np

from ninepool_ti.errors import ConfigError, InputError
from ninepool_ti.game.heuristics import heuristic_q
from ninepool_ti.game.omega.macro import kind_codes
from ninepool_ti.game.runout import play_runs
from ninepool_ti.game.search_game import NineBall, NineState
from ninepool_ti.physics import make_table

#: The model that ships with the package (``value=runout``).
DEFAULT = os.path.join(os.path.dirname(__file__), "data", "runout_value.json")

#: The heuristic pot chance the features read (the ``mcts`` player's aim spread under noise).
SIGMA_DEG = 0.3

#: What ``position_features`` returns, in order.
FEATURES = (
    "bias",
    "p_best",  # the heuristic pot chance P = (Q + 1) / 2 of the best macro
    "p_second",
    "p_third",
    "logit_p_best",
    "macros_above_half",  # macros with P > 1/2, over 8
    "macros",  # len(Omega(s)), over 8
    "balls_left",  # object balls on the table, over 9
    "balls_left_sq",
    "p_best_x_balls_left",
    "cue_to_ball_on",  # metres
    "closest_pair",  # the closest two object balls' centre distance (m), at most 0.5
    "close_pairs",  # object-ball pairs within 0.12 m, over 4
    "nine_alone",  # only the 9 is left
    "p_best_direct",
    "p_best_bank_or_kick",
    "p_best_combo",
    "directs",  # over 8
    "banks_or_kicks",
    "combos",
)

_KIND_GROUPS = ((0,), (1, 2), (3,))  # KERNEL_KINDS indices: direct, bank or kick, combo


def position_features(balls, on_table, macros, q=None) -> np.ndarray:
    """[len(FEATURES)] the features of one position: ``balls`` [10, 2], ``on_table`` [10],
    ``macros`` its Omega(s) and ``q`` their heuristic Q (computed when not given)."""
    qs = None if q is None else [q]
    return features_batch([np.asarray(balls, float)], [on_table], [macros], qs)[0]


def features_batch(balls, on_table, macros_per_state, q_per_state=None) -> np.ndarray:
    """[S, len(FEATURES)] ``position_features`` of S positions at once (numpy over the
    batch: the search asks for hundreds of next states at a time)."""
    b = np.asarray(balls, float).reshape(-1, 10, 2)
    on = np.asarray(on_table, bool).reshape(-1, 10)
    S = len(b)
    out = np.zeros((S, len(FEATURES)))
    if S == 0:
        return out
    sizes = [len(m) for m in macros_per_state]
    width = max(max(sizes), 1)
    qq = np.full((S, width), -np.inf)  # the heuristic Q, padded
    kinds = np.full((S, width), -1)
    for i, ms in enumerate(macros_per_state):
        k = sizes[i]
        if k:
            q = heuristic_q(ms, SIGMA_DEG) if q_per_state is None else q_per_state[i]
            qq[i, :k] = q
            kinds[i, :k] = kind_codes(ms)[:k]
    live = np.isfinite(qq)
    p = (qq + 1.0) / 2.0  # the heuristic pot chances
    ranked = -np.sort(-p, axis=1)
    top = np.zeros((S, 3))
    m = min(3, width)
    top[:, :m] = np.where(np.isfinite(ranked[:, :m]), ranked[:, :m], 0.0)
    p1 = np.clip(top[:, 0], 1e-3, 1.0 - 1e-3)
    n = on[:, 1:].sum(axis=1)
    low = np.argmax(on[:, 1:], axis=1) + 1  # the ball on: the lowest on the table
    d_low = np.linalg.norm(b[:, 0] - b[np.arange(S), low], axis=-1)
    d_low[n == 0] = 0.0
    obj = b[:, 1:]
    dd = np.linalg.norm(obj[:, :, None] - obj[:, None], axis=-1)  # [S, 9, 9]
    pair = on[:, 1:, None] & on[:, None, 1:] & ~np.eye(9, dtype=bool)
    closest = np.where(pair, dd, np.inf).min(axis=(1, 2))
    closest[n < 2] = 1.0
    close = (pair & (dd < 0.12)).sum(axis=(1, 2)) / 2.0
    out[:, 0] = 1.0
    out[:, 1:4] = top
    out[:, 4] = np.log(p1 / (1.0 - p1))
    out[:, 5] = (live & (qq > 0)).sum(axis=1) / 8.0
    out[:, 6] = np.array(sizes) / 8.0
    out[:, 7] = n / 9.0
    out[:, 8] = out[:, 7] ** 2
    out[:, 9] = top[:, 0] * n / 9.0
    out[:, 10] = d_low
    out[:, 11] = np.minimum(closest, 0.5)
    out[:, 12] = close / 4.0
    out[:, 13] = (on[:, 9] & (n == 1)).astype(float)
    for j, group in enumerate(_KIND_GROUPS):
        in_group = live & np.isin(kinds, group)
        out[:, 14 + j] = np.where(in_group, p, 0.0).max(axis=1)
        out[:, 17 + j] = in_group.sum(axis=1) / 8.0
    return out


def _sigmoid(z):
    return 1.0 / (1.0 + np.exp(-z))


def fit(X, y, l2: float = 1e-3, iterations: int = 50) -> np.ndarray:
    """[F] logistic-regression weights of labels ``y`` [N] (0/1) on features ``X`` [N, F]
    (Newton's method, an L2 penalty of ``l2`` on every weight)."""
    X, y = np.asarray(X, float), np.asarray(y, float)
    if X.ndim != 2 or len(X) != len(y) or len(y) == 0:
        raise InputError(f"fit needs X [N, F] and y [N] with N > 0, got {X.shape} and {y.shape}")
    w = np.zeros(X.shape[1])
    eye = l2 * np.eye(len(w))
    for _ in range(iterations):
        p = _sigmoid(X @ w)
        grad = X.T @ (p - y) / len(y) + l2 * w
        hess = (X * (p * (1.0 - p))[:, None]).T @ X / len(y) + eye
        step = np.linalg.solve(hess, grad)
        w -= step
        if np.abs(step).max() < 1e-12:
            break
    return w


# A logistic weight beyond this is no fit's: exp overflows on ordinary features long before.
WEIGHT_MAX = 1e6


class RunOutValue:
    """V(s) = sigmoid(w . position_features(s)); ``provenance`` says where ``w`` came from."""

    def __init__(self, weights, provenance: dict | None = None):
        self.weights = np.asarray(weights, float)
        if self.weights.shape != (len(FEATURES),):
            got = len(self.weights) if self.weights.ndim == 1 else f"shape {self.weights.shape}"
            raise ConfigError(f"a run-out value needs {len(FEATURES)} weights, got {got}")
        bad = np.flatnonzero(~(np.abs(self.weights) <= WEIGHT_MAX))  # NaN fails too
        if len(bad):
            raise ConfigError(
                f"weight {bad[0]} ({FEATURES[bad[0]]}) is {self.weights[bad[0]]:g}: a run-out "
                f"value's weights are finite, within +-{WEIGHT_MAX:g} (refit with ninepool "
                "fit-value)"
            )
        self.provenance = dict(provenance or {})

    def probability(self, X) -> np.ndarray:
        """[N] V of positions whose features are ``X`` [N, F]."""
        return _sigmoid(np.asarray(X, float) @ self.weights)

    def best_q(self, balls, on_table, macros_per_state) -> np.ndarray:
        """[S] 2 V(s) - 1, V on the reward scale (+1 a run-out, -1 a miss), of S positions
        (``features_batch``'s arguments): what the search and the learner value a next
        state by."""
        return 2.0 * self.probability(features_batch(balls, on_table, macros_per_state)) - 1.0

    def record(self) -> dict:
        """What ``save`` writes and ``load`` reads."""
        return {
            "features": list(FEATURES),
            "weights": self.weights.tolist(),
            "provenance": self.provenance,
        }

    def save(self, path: str) -> None:
        """Write the model to ``path`` (its folder must exist), whole or not at all."""
        tmp = path + ".tmp"
        with open(tmp, "w") as f:
            json.dump(self.record(), f, indent=1)
        os.replace(tmp, path)  # never half-written

    @classmethod
    def load(cls, path: str) -> "RunOutValue":
        try:
            with open(path) as f:
                record = json.load(f)
        except FileNotFoundError:
            raise ConfigError(f"no such run-out value file: {path}") from None
        except (OSError, ValueError) as e:
            raise ConfigError(f"cannot read run-out value file {path}: {e}") from None
        if not isinstance(record, dict) or record.get("features") != list(FEATURES):
            raise ConfigError(
                f"{path} is not a run-out value of these features (fit one with ninepool fit-value)"
            )
        w = record.get("weights")
        if not isinstance(w, list) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in w
        ):
            raise ConfigError(f"{path}: 'weights' must be a list of {len(FEATURES)} numbers")
        try:
            return cls(w, record.get("provenance"))
        except (ConfigError, TypeError, ValueError) as e:
            raise ConfigError(f"{path}: {e}") from None


def load_value(spec) -> RunOutValue | None:
    """The ``value`` option of the planners: ``""`` or ``"none"`` none, ``"runout"`` the
    model that ships (``DEFAULT``), else the path of a model file."""
    if isinstance(spec, RunOutValue):
        return spec
    if spec in ("", "none", None):
        return None
    if not isinstance(spec, str):
        raise ConfigError(f"agent option 'value' must be 'none', 'runout' or a file, not {spec!r}")
    return RunOutValue.load(DEFAULT if spec == "runout" else spec)


class ValueEvaluator:
    """``base`` (a ``search.Evaluator``) with each state's Q shifted so that its best macro is
    worth 2 V(s) - 1; pi and anything else are the base's."""

    def __init__(self, base, value: RunOutValue):
        self.base = base
        self.value = value

    def q(self, states, macros_per_state):
        out = [np.array(v, dtype=np.float64) for v in self.base.q(states, macros_per_state)]
        live = [i for i, v in enumerate(out) if len(v)]
        for i, vi in zip(live, self._values(states, macros_per_state, live)):
            # (Q - max Q) + v: the best macro is worth v exactly, as best_q says.
            out[i] -= out[i].max()
            out[i] += vi
        return out

    def best_q(self, states, macros_per_state):
        """``max_A`` of ``q``: 2 V(s) - 1 (0 for a state without macros), without calling the
        base. The search's next states need only this (``search.protocols.Evaluator``), so a
        net base runs on the root's states alone."""
        out = np.zeros(len(states))
        live = [i for i, m in enumerate(macros_per_state) if len(m)]
        out[live] = self._values(states, macros_per_state, live)
        return out

    def _values(self, states, macros_per_state, live) -> np.ndarray:
        """2 V(s) - 1 of ``states[i]`` for ``i`` in ``live``."""
        if not live:
            return np.zeros(0)
        return self.value.best_q(
            [states[i].balls for i in live],
            [states[i].on_table for i in live],
            [macros_per_state[i] for i in live],
        )

    def __getattr__(self, name):  # policy, policy_batch, ...: the base's
        return getattr(self.base, name)


def collect(
    agent, games, seed: int, noise="fastfiz", table=None, side_by_side: int = 16, on_game=None
):
    """(X [N, F], y [N], game [N], results) of every position ``agent`` shot from in
    ``games`` of the run-out protocol (``play_runs``; ``on_game(result)`` sees each finished
    game), each position labelled by whether its game ran out."""
    table = table or make_table("9ft")
    omega = NineBall(table, max_macros=getattr(agent, "max_macros", 8))
    rows, game_of = [], []

    def on_shot(g, state, decision, record):
        s = NineState(np.asarray(state.balls, float), np.asarray(state.on_table, bool))
        rows.append(position_features(s.balls, s.on_table, omega.macros(s)))
        game_of.append(g)

    results = play_runs(
        agent,
        games,
        seed,
        noise,
        table,
        side_by_side=side_by_side,
        on_shot=on_shot,
        on_game=on_game,
    )
    ran = {r.game: r.run_out for r in results}
    X = np.array(rows).reshape(len(rows), len(FEATURES))
    y = np.array([float(ran[g]) for g in game_of])
    return X, y, np.array(game_of, dtype=np.int64), results
