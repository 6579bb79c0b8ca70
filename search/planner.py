"""``plan``: one decision of the macro/micro tree search (Chen & Li, §III-C, Algorithm 1).

One call builds a tree at ``state``:

1. The evaluator gives the prior ``Q(s, A)`` and mean micro ``pi(s, A)`` of every macro.
2. Trials are proposed ``K = config.batch_size`` at a time. Their macros are chosen by the
   UCB rule with virtual visits (``search.select.select_batch``), their micros are
   ``clip(pi(s, A) + sigma * N(0, I))``, and the batch is simulated with ONE
   ``game.simulate`` call per distinct macro of the batch (ascending macro index, rows in
   proposal order). All non-terminal next states of the batch are valued with ONE
   ``evaluator.q`` call: a trial's value is ``r + gamma * max_A' Q(s', A')``, or just ``r``
   when ``s'`` is terminal (or has no macro).
3. The trial values are fed to the renewal rule (``search.renewal``) in proposal order. When
   it says STOP, the remaining trials of the batch are discarded (never enter the tree), so
   the stopping trial is the paper's whatever ``K``.
4. Decision: ``A* = argmax_A Q(s, A)`` over the root's sub-node values, then ``a*`` = the
   child of ``A*`` with the highest value (ties: lowest macro index, earliest child).

Options (``SearchConfig``): ``robust`` re-ranks ``A*``'s best children by their mean value
under noisy re-simulation; ``stopping="anytime"`` changes the refresh margin; ``depth=2``
replaces ``max_A' Q(s', A')`` by a small second-level search at ``s'``.

``plan_steps`` is the same search as a generator of the calls it makes to the game and the
evaluator (``search.batch.Call``): ``plan`` runs it making each call as it comes, and
``search.batch.run_batch`` runs the searches of many roots side by side, merging their calls
of one round into one call each (``plan_batch``), each root's search unchanged.
"""

from __future__ import annotations

import collections.abc
import dataclasses
import math
from typing import Any, List, Optional, Sequence, Tuple, Union

import numpy as np

from search.batch import call, run_batch, run_steps
from search.config import SearchConfig
from search.protocols import Evaluator, MacroGame, MicroSpace
from search.renewal import RenewalRule, RenewalStep
from search.select import select_batch
from search.tree import NO_CHILD, NOT_A_TRIAL, ROOT, Tree

#: ``Decision.stopped_by`` when Algorithm 1 said stop.
STOPPED_BY_RENEWAL = "renewal"
#: ``Decision.stopped_by`` when ``SearchConfig.max_trials`` was reached first.
STOPPED_BY_MAX_TRIALS = "max_trials"

#: Number of independent random streams a search draws from (root trials, second-level
#: trials, robust noise seeds), so that turning one option on does not shift the others.
_NUM_STREAMS = 3
_SEED_BITS = 63

RngLike = Union[None, int, np.random.Generator, np.random.SeedSequence]


@dataclasses.dataclass
class SearchStats:
    """Counters of one search (for batching checks and benchmarks)."""

    simulate_calls: int = 0  # calls to game.simulate, all levels
    simulated_rows: int = 0  # micros simulated by those calls, discarded ones included
    noisy_simulate_calls: int = 0  # calls to game.simulate_noisy (robust option)
    q_calls: int = 0  # calls to evaluator.q
    best_q_calls: int = 0  # calls to evaluator.best_q (optional: next states' max Q only)
    policy_calls: int = 0  # calls to evaluator.policy
    batches: int = 0  # root batches proposed
    discarded_trials: int = 0  # root trials simulated after the stopping trial


@dataclasses.dataclass(frozen=True)
class Trials:
    """The root trials of a search in trial order (renewal index ``l = 1 .. L``).

    The learner's raw material: each row is a ``(s, A, a, r, s', terminal)`` transition of
    the paper's "Parameters update" plus the trial value used as the target of ``Q(s, A)``.
    """

    macro_index: np.ndarray  # [L] int64 index of A in game.macros(s)
    micro: np.ndarray  # [L, d] float64 micro played (clipped)
    reward: np.ndarray  # [L] float64
    terminal: np.ndarray  # [L] bool
    value: np.ndarray  # [L] float64 r + gamma * continuation
    next_state: List[Any]  # [L] opaque states s'
    child: np.ndarray  # [L] int64 child id in Decision.tree


@dataclasses.dataclass(frozen=True)
class Decision:
    """What ``plan`` returns: the chosen play and the search record.

    The chosen transition ``(state, macro, micro, reward, next_state, terminal)`` is the
    simulated one of the chosen child (the real environment may land elsewhere); ``value``
    is the target for ``Q(state, macro)``: ``r + gamma * continuation`` of that child (the
    mean over noise draws when ``robust`` chose it, the prior when ``A*`` had no child).
    """

    state: Any
    macro_index: int  # index of A* in game.macros(state)
    macro: Any  # A*
    micro: np.ndarray  # [d] a*, clipped to the micro space
    value: float  # value of (A*, a*) used for the choice
    child: int  # child id of a* in tree, NO_CHILD when A* had no child (a* = pi(s, A*))
    reward: float  # simulated reward of a* (nan when child == NO_CHILD)
    next_state: Any  # simulated next state of a* (None when child == NO_CHILD)
    terminal: bool  # simulated terminal flag of a* (False when child == NO_CHILD)
    macro_values: np.ndarray  # [num_macros] root Q(s, A) after the search
    visit_counts: np.ndarray  # [num_macros] root N(s, A) after the search
    num_trials: int  # renewal trials kept, l at the stop
    refreshes: Tuple[int, ...]  # 1-based trial indices at which Algorithm 1 refreshed
    stopped_by: str  # STOPPED_BY_RENEWAL or STOPPED_BY_MAX_TRIALS
    robust_children: np.ndarray  # [C] child ids re-simulated by the robust option, else [0]
    robust_values: np.ndarray  # [C] their mean values over the noise draws, else [0]
    tree: Tree  # the whole search tree (shrunk)
    stats: SearchStats
    robust_replays: Optional["RobustReplays"] = None  # the noisy replays, when robust > 0

    @property
    def trials(self) -> Trials:
        """The root trials in trial order (see ``Trials``)."""
        tree = self.tree
        kept = np.flatnonzero(tree.child_trial != NOT_A_TRIAL)
        kept = kept[np.argsort(tree.child_trial[kept], kind="stable")]
        return Trials(
            macro_index=tree.sub_macro_index[tree.child_sub[kept]],
            micro=tree.child_micro[kept],
            reward=tree.child_reward[kept],
            terminal=tree.child_terminal[kept],
            value=tree.child_value[kept],
            next_state=[tree.child_next_state[c] for c in kept],
            child=kept,
        )


@dataclasses.dataclass(frozen=True)
class RobustReplays:
    """The noisy replays of the robust option, ``M = config.robust`` per candidate (with
    ``robust_halving``, more for the candidates kept, each round's rows after the last's).

    Each row is a transition of the game under its noise model: ``(s, A_c, a_c + noise, r,
    s', terminal)`` for candidate ``c``; a learner can use them as Q(s, A_c) samples.
    """

    candidate: np.ndarray  # [C * M] int64 index into Decision.robust_children
    reward: np.ndarray  # [C * M] float64
    terminal: np.ndarray  # [C * M] bool
    value: np.ndarray  # [C * M] float64 r + gamma * max Q(s', .)
    next_state: List[Any]  # [C * M] opaque states s'

    @staticmethod
    def concat(parts: Sequence["RobustReplays"]) -> "RobustReplays":
        """The rows of ``parts`` one after the other."""
        return RobustReplays(
            np.concatenate([p.candidate for p in parts]),
            np.concatenate([p.reward for p in parts]),
            np.concatenate([p.terminal for p in parts]),
            np.concatenate([p.value for p in parts]),
            [x for p in parts for x in p.next_state],
        )


@dataclasses.dataclass
class _Outcome:
    """Simulated outcomes of ``K`` rows, in row order."""

    next_states: List[Any]  # [K]
    rewards: np.ndarray  # [K] float64
    terminal: np.ndarray  # [K] bool


@dataclasses.dataclass
class _NextValues:
    """Evaluator view of ``K`` next states."""

    macros: List[Optional[Sequence[Any]]]  # [K] Omega(s') as the game gave it, or None
    priors: List[Optional[np.ndarray]]  # [K] Q(s', .) or None
    best: List[float]  # [K] max_A' Q(s', A'), 0 where macros is None


@dataclasses.dataclass
class _SecondLevel:
    """A second-level search at one next state, to be copied into the tree if kept."""

    macros: Sequence[Any]
    prior: np.ndarray  # [num_macros']
    policy: np.ndarray  # [num_macros', d]
    macro_index: np.ndarray  # [B]
    micros: np.ndarray  # [B, d]
    outcome: _Outcome  # B rows
    values: np.ndarray  # [B]
    value: float  # max over sub-node values, the continuation used at the root


def plan(
    game: MacroGame,
    evaluator: Evaluator,
    state: Any,
    config: Optional[SearchConfig] = None,
    rng: RngLike = None,
) -> Decision:
    """Search from ``state`` and return the paper's decision ``(A*, a*)``.

    Args:
        game: the ``MacroGame`` (a ``NoisyMacroGame`` when ``config.robust > 0``).
        evaluator: the ``Evaluator`` giving ``Q`` and ``pi``.
        state: the state to decide in; ``game.macros(state)`` must not be empty.
        config: a ``SearchConfig`` (the paper's defaults when ``None``).
        rng: a seed (int or ``SeedSequence``) or a ``numpy.random.Generator``; the same seed
            gives the same decision. ``None`` draws fresh OS entropy (not reproducible).

    Returns:
        A ``Decision`` holding the choice and the whole search record.
    """
    return run_steps(plan_steps(game, evaluator, state, config, rng))


def plan_batch(
    games: Union[MacroGame, Sequence[MacroGame]],
    evaluator: Evaluator,
    states: Sequence[Any],
    config: Optional[SearchConfig] = None,
    rngs: Optional[Sequence[RngLike]] = None,
) -> List[Decision]:
    """``plan`` at each of ``B`` roots, the searches side by side (``search.batch.run_batch``).

    Each root is searched exactly as ``plan(games[i], evaluator, states[i], config, rngs[i])``
    would search it (its own trials, renewal stopping, robust replays and seed); what changes
    is how the calls are made: in each round every unfinished search asks for one call, and
    the ``evaluator.q`` calls of a round become one call, as do the game's simulations where
    the game can merge them (``search.batch``). ``games`` is one game for every root or one
    per root; ``rngs`` one seed or generator per root (default: fresh OS entropy). A
    deterministic game and evaluator give the decisions ``plan`` gives, root by root.
    """
    if not isinstance(states, collections.abc.Iterable) or isinstance(states, (str, bytes)):
        raise TypeError(f"plan_batch takes a sequence of states, not {type(states).__name__}")
    states = list(states)
    if rngs is not None and not isinstance(rngs, collections.abc.Iterable):
        raise TypeError(
            f"plan_batch takes one seed or generator per state in rngs (a sequence), not "
            f"{type(rngs).__name__}: rngs=[0, 1, ...]"
        )
    if isinstance(games, collections.abc.Sequence):
        games = list(games)
        if len(games) != len(states):
            raise ValueError(f"plan_batch got {len(games)} games for {len(states)} states")
    else:
        games = [games] * len(states)
    rngs = [None] * len(states) if rngs is None else list(rngs)
    if len(rngs) != len(states):
        raise ValueError(f"plan_batch got {len(rngs)} rngs for {len(states)} states")
    return run_batch(plan_steps(g, evaluator, s, config, r) for g, s, r in zip(games, states, rngs))


def plan_steps(
    game: MacroGame,
    evaluator: Evaluator,
    state: Any,
    config: Optional[SearchConfig] = None,
    rng: RngLike = None,
):
    """``plan`` as a generator: it yields each call it makes to ``game`` and ``evaluator`` (a
    ``search.batch.Call``), is sent the call's result, and returns the ``Decision``. Run it
    with ``search.batch.run_steps`` (one search) or ``run_batch`` (many side by side). The
    arguments are ``plan``'s.
    """
    config = SearchConfig() if config is None else config
    if not isinstance(config, SearchConfig):
        raise TypeError(
            f"config must be a search.SearchConfig (or None), not {type(config).__name__}: "
            "SearchConfig(**settings)"
        )
    space = getattr(game, "micro_space", None)
    if not isinstance(space, MicroSpace):
        raise TypeError("game.micro_space must be a search.MicroSpace")
    if config.robust > 0 and not callable(getattr(game, "simulate_noisy", None)):
        raise TypeError("config.robust > 0 needs a game with simulate_noisy (NoisyMacroGame)")
    root_rng, second_rng, robust_rng = _streams(rng, (True, config.depth == 2, config.robust > 0))
    root_noise = _NormalStream(root_rng, space.dim, scale=space.sigma)
    stats = SearchStats()

    macros = list(game.macros(state))
    if not macros:
        raise ValueError("game.macros(state) is empty: there is nothing to decide")
    prior = (yield from _q(evaluator, [state], [macros], stats))[0]
    policy = yield from _policy(evaluator, state, macros, space.dim, stats)
    tree = Tree.empty(space.dim)
    tree.add_node(state, macros, prior, policy)
    # The root's sub-nodes are the tree's first ones, so a root macro's index is its
    # sub-node id, and a slice (a view) reads them without a gather.
    root_rows = slice(0, len(macros))
    assert tree.node_first_sub[ROOT] == 0

    rule = RenewalRule.from_config(config)
    stopped_by = None
    # The loop runs once per batch: once per trial at the paper's K = 1, so what it reads
    # every time is taken out of the objects first.
    batch_size, max_trials, alpha = config.batch_size, config.max_trials, config.alpha
    # gamma as a Python float: the trial values below are Python arithmetic, which gives
    # numpy's float64 results only on float64 operands (a np.float32 gamma would not).
    mean_first, gamma, depth2 = config.mean_first, float(config.gamma), config.depth == 2
    simulate_batch = _batch_simulator(game)
    while stopped_by is None:
        k = batch_size
        if max_trials is not None:
            # Never simulate beyond the cap: these rows could only be discarded.
            k = min(k, max_trials - rule.l)
        stats.batches += 1
        root_visits = tree.sub_visits[root_rows]
        macro_index = select_batch(tree.sub_value[root_rows], root_visits, alpha, k)
        noise = root_noise.take(k)  # already scaled by sigma (a view: copy before editing)
        if mean_first:
            # The first trial of a sub-node never tried before plays pi(s, A) itself.
            rows = np.flatnonzero(root_visits[macro_index] == 0)
            if len(rows):  # only until every sub-node has a child: skip the unique after
                first = np.unique(macro_index[rows], return_index=True)[1]
                noise = noise.copy()
                noise[rows[first]] = 0.0
        # A fresh array (a gather; take costs less than fancy indexing): clipped in place.
        micros = policy.take(macro_index, axis=0)
        micros += noise
        space.clip(micros, out=micros)
        outcome = yield from _simulate_grouped(
            game, state, macros, macro_index, micros, stats, simulate_batch
        )
        next_values = yield from _evaluate_next(game, evaluator, outcome, stats, priors=depth2)
        if depth2:
            second = yield from _second_level_batch(
                game, evaluator, outcome, next_values, config, second_rng, stats
            )
            continuation = [0.0 if s is None else s.value for s in second]
        else:
            second = None
            continuation = next_values.best
        # Terminal rows have no continuation: _evaluate_next and _second_level_batch leave
        # their entry 0. On Python floats (float64 operands, so the same doubles as numpy's
        # r + gamma * c): the renewal rule reads them one by one, and a batch has few rows.
        rewards = outcome.rewards.tolist()
        values = [r + gamma * c for r, c in zip(rewards, continuation)]

        # The renewal rule takes the values in trial order and says how many rows are kept
        # (k was capped above, so max_trials can only be reached on the last row).
        first_trial = rule.l + 1
        kept, verdict = rule.feed(values)
        if verdict is RenewalStep.STOP:
            stopped_by = STOPPED_BY_RENEWAL
        elif max_trials is not None and rule.l >= max_trials:
            stopped_by = STOPPED_BY_MAX_TRIALS
        # Trials after the stop were simulated, but the paper would never have made them:
        # they are dropped.
        stats.discarded_trials += k - kept
        # The kept trials become children of the root's sub-nodes, whose ids are the macro
        # indices. One row (every batch at the paper's K = 1) goes to add_child as Python
        # scalars: add_children's array path costs more for one.
        if kept == 1:
            children = [
                tree.add_child(
                    macro_index.item(0),
                    micros[0],
                    rewards[0],
                    bool(outcome.terminal[0]),
                    values[0],
                    outcome.next_states[0],
                    first_trial,
                )
            ]
        else:
            children = tree.add_children(
                macro_index[:kept],
                micros[:kept],
                rewards[:kept],
                outcome.terminal[:kept],
                values[:kept],
                outcome.next_states[:kept],
                np.arange(first_trial, first_trial + kept),
            )
        if second is not None:
            for j in range(kept):
                if second[j] is not None:
                    _attach_second_level(tree, int(children[j]), outcome.next_states[j], second[j])

    return (
        yield from _decide(
            game, evaluator, state, macros, tree, rule, stopped_by, config, robust_rng, stats
        )
    )


# --- helpers ------------------------------------------------------------------------------


class _NormalStream:
    """Standard normal rows ``[k, d]`` from ``rng`` times ``scale``, drawn in blocks.

    numpy's generators give the same normals however the draws are chunked, so a block of
    256 rows served ``k`` at a time is exactly the sequence of ``k``-row draws, without a
    generator call per batch (the paper's K = 1 makes one per trial).
    """

    def __init__(self, rng: np.random.Generator, dim: int, block: int = 256, scale=1.0):
        self.rng, self.dim, self.block = rng, dim, block
        self.scale = np.asarray(scale, dtype=np.float64)  # [dim] or scalar, times each row
        self.buf = np.empty((0, dim))
        self.pos = 0

    def take(self, k: int) -> np.ndarray:
        """The next ``k`` rows, times ``scale`` (a view into the block: do not modify)."""
        if self.pos + k > len(self.buf):
            rest = self.buf[self.pos :]
            fresh = self.rng.standard_normal((max(self.block, k), self.dim)) * self.scale
            self.buf = np.concatenate([rest, fresh])
            self.pos = 0
        out = self.buf[self.pos : self.pos + k]
        self.pos += k
        return out


def _streams(rng: RngLike, used: Sequence[bool]) -> Tuple[Optional[np.random.Generator], ...]:
    """Independent generators for root trials, second-level trials and robust seeds; ``None``
    for a stream whose ``used`` flag is false (making a generator costs more than a trial).
    A stream is the same whether the others are made or not."""
    if isinstance(rng, np.random.Generator):
        seed_seq = np.random.SeedSequence(rng.integers(0, 2**_SEED_BITS, size=4).tolist())
    elif isinstance(rng, np.random.SeedSequence):
        # A copy as given: spawning from the caller's own would change it, and the same
        # SeedSequence passed again would give another decision.
        seed_seq = np.random.SeedSequence(
            rng.entropy, spawn_key=rng.spawn_key, pool_size=rng.pool_size
        )
    else:
        try:
            if isinstance(rng, (bool, np.bool_, float)):
                raise TypeError
            seed_seq = np.random.SeedSequence(rng)
        except (TypeError, ValueError):
            raise TypeError(
                "rng must be a seed (an integer >= 0, or a sequence of them, or a numpy "
                f"SeedSequence), a numpy Generator or None, not {rng!r}"
            ) from None
    children = seed_seq.spawn(_NUM_STREAMS)
    return tuple(np.random.default_rng(s) if u else None for s, u in zip(children, used))


def _q(
    evaluator: Evaluator,
    states: Sequence[Any],
    macros_per_state: Sequence[Sequence[Any]],
    stats: SearchStats,
) -> List[np.ndarray]:
    """``evaluator.q`` with its output checked: ``B`` arrays ``[len(macros_i)]``."""
    stats.q_calls += 1
    out = yield from call(evaluator, "q", states, macros_per_state)
    if len(out) != len(states):
        raise ValueError(f"evaluator.q returned {len(out)} arrays for {len(states)} states")
    checked = []
    for values, macros in zip(out, macros_per_state):
        values = np.asarray(values, dtype=np.float64)
        if values.shape != (len(macros),):
            raise ValueError(f"evaluator.q returned shape {values.shape}, want ({len(macros)},)")
        checked.append(values)
    # One finiteness test for the whole batch (a test per state cost more than the loop).
    if checked and not np.isfinite(np.concatenate(checked)).all():
        raise ValueError("evaluator.q returned non-finite values")
    return checked


def _best_q(
    evaluator: Evaluator,
    states: Sequence[Any],
    macros_per_state: Sequence[Sequence[Any]],
    stats: SearchStats,
) -> List[float]:
    """``evaluator.best_q`` checked: ``B`` finite floats, ``max_A Q(s, A)`` of each state."""
    stats.best_q_calls += 1
    out = yield from call(evaluator, "best_q", states, macros_per_state)
    values = np.asarray(out, dtype=np.float64)
    if values.shape != (len(states),):
        raise ValueError(f"evaluator.best_q returned shape {values.shape}, want ({len(states)},)")
    if not np.isfinite(values).all():
        raise ValueError("evaluator.best_q returned non-finite values")
    return values.tolist()


def _policy(
    evaluator: Evaluator, state: Any, macros: Sequence[Any], dim: int, stats: SearchStats
) -> np.ndarray:
    """``evaluator.policy`` checked to be finite ``[len(macros), dim]``."""
    stats.policy_calls += 1
    means = np.asarray((yield from call(evaluator, "policy", state, macros)), dtype=np.float64)
    if means.shape != (len(macros), dim):
        raise ValueError(
            f"evaluator.policy returned shape {means.shape}, want ({len(macros)}, {dim})"
        )
    if not np.all(np.isfinite(means)):
        raise ValueError("evaluator.policy returned non-finite micros")
    return means


def _check_outcome(result: Any, k: int, what: str) -> _Outcome:
    try:
        next_states, rewards, terminal = result
    except (TypeError, ValueError):
        raise TypeError(
            f"game.{what} must return (next_states, rewards, terminal), not {_described(result)}"
        ) from None
    if type(next_states) is not list:
        if not isinstance(next_states, collections.abc.Iterable):
            raise TypeError(
                f"game.{what} must return a sequence of {k} next states first, not "
                f"{type(next_states).__name__}"
            )
        next_states = list(next_states)
    rewards = np.asarray(rewards, dtype=np.float64)
    terminal = np.asarray(terminal, dtype=bool)
    if len(next_states) != k or rewards.shape != (k,) or terminal.shape != (k,):
        raise ValueError(
            f"game.{what} on {k} micros returned {len(next_states)} states, rewards "
            f"{rewards.shape} and terminal {terminal.shape}, where it should return {k} "
            f"states, rewards ({k},) and terminal ({k},)"
        )
    # On Python floats: for the few rows of a batch, cheaper than two numpy calls.
    if not all(map(math.isfinite, rewards.tolist())):
        raise ValueError(f"game.{what} returned non-finite rewards")
    return _Outcome(next_states, rewards, terminal)


def _described(value: Any) -> str:
    """A short description of what a game returned: its type, and its length if it has one."""
    try:
        return f"a {type(value).__name__} of {len(value)}"
    except TypeError:
        return f"a {type(value).__name__}"


def _batch_simulator(game: MacroGame) -> bool:
    """Whether the game has ``simulate_batch`` (a ``BatchMacroGame``)."""
    return callable(getattr(game, "simulate_batch", None))


def _simulate_grouped(
    game: MacroGame,
    state: Any,
    macros: Sequence[Any],
    macro_index: np.ndarray,
    micros: np.ndarray,
    stats: SearchStats,
    batch: Optional[bool] = None,
):
    """Simulate ``K`` proposals: ONE ``game.simulate_batch`` call when the game has it
    (``BatchMacroGame``), else one ``game.simulate`` call per distinct macro.

    Groups are simulated in ascending macro index, rows of a group in proposal order; the
    outcomes are scattered back to proposal order. ``batch`` is
    ``_batch_simulator(game)`` when the caller has looked it up already.
    """
    k = len(macro_index)
    if batch is None:
        batch = _batch_simulator(game)
    if batch:
        stats.simulate_calls += 1
        stats.simulated_rows += k
        rows_macros = [macros[a] for a in macro_index.tolist()]
        result = yield from call(game, "simulate_batch", state, rows_macros, micros)
        return _check_outcome(result, k, "simulate_batch")
    next_states: List[Any] = [None] * k
    rewards = np.empty(k)
    terminal = np.empty(k, dtype=bool)
    for a in np.unique(macro_index):
        rows = np.flatnonzero(macro_index == a)
        stats.simulate_calls += 1
        stats.simulated_rows += len(rows)
        result = yield from call(game, "simulate", state, macros[int(a)], micros[rows])
        group = _check_outcome(result, len(rows), "simulate")
        for row, s in zip(rows, group.next_states):
            next_states[row] = s
        rewards[rows] = group.rewards
        terminal[rows] = group.terminal
    return _Outcome(next_states, rewards, terminal)


def _evaluate_next(
    game: MacroGame,
    evaluator: Evaluator,
    outcome: _Outcome,
    stats: SearchStats,
    priors: bool = True,
):
    """Macros and ``Q`` of every non-terminal next state, in ONE ``evaluator.q`` call; with
    ``priors=False`` (only the best values are wanted) ONE ``evaluator.best_q`` call where the
    evaluator has it, the priors then left None.

    A non-terminal state with no macro gets no continuation, like a terminal one.
    """
    terminal = outcome.terminal.tolist()
    k = len(terminal)
    macros: List[Optional[Sequence[Any]]] = [None] * k
    prior_values: List[Optional[np.ndarray]] = [None] * k
    best = [0.0] * k
    live = []
    for j, done in enumerate(terminal):
        if done:
            continue
        options = game.macros(outcome.next_states[j])
        if not isinstance(options, collections.abc.Sequence):
            options = list(options)
        # Kept as the game gave it: a lazy sequence (nine-ball's MacroSet) stays unbuilt.
        if len(options):
            macros[j] = options
            live.append(j)
    if live and not priors and callable(getattr(evaluator, "best_q", None)):
        values = yield from _best_q(
            evaluator, [outcome.next_states[j] for j in live], [macros[j] for j in live], stats
        )
        for j, value in zip(live, values):
            best[j] = value
    elif live:
        q_values = yield from _q(
            evaluator, [outcome.next_states[j] for j in live], [macros[j] for j in live], stats
        )
        for j, values in zip(live, q_values):
            prior_values[j] = values
            best[j] = float(values.max())  # numpy's max (Python's differs on -0.0 vs 0.0)
    return _NextValues(macros, prior_values, best)


def _second_level_batch(
    game: MacroGame,
    evaluator: Evaluator,
    outcome: _Outcome,
    next_values: _NextValues,
    config: SearchConfig,
    rng: np.random.Generator,
    stats: SearchStats,
):
    """A fixed-budget search at every non-terminal next state of a root batch.

    At each ``s'``: ``B = depth2_trials`` proposals in one round, macros by the UCB rule
    with virtual visits on the priors ``Q(s', .)``, micros ``clip(pi(s', A') + noise)``,
    one ``simulate`` call per (``s'``, macro) group; all ``s''`` of the whole root batch are
    valued in one ``evaluator.q`` call. The value of ``s'`` is then ``max_A'`` of its
    sub-node values (max child value, or the prior for a macro left without a trial), i.e.
    the paper's node value one level down. No renewal rule there: the cost per root trial
    is bounded by ``B`` simulated rows and one ``policy`` call.
    """
    space = game.micro_space
    budget = config.depth2_trials
    pending = []
    for j, options in enumerate(next_values.macros):
        if options is None:
            continue
        state = outcome.next_states[j]
        prior = next_values.priors[j]
        policy = yield from _policy(evaluator, state, options, space.dim, stats)
        index = select_batch(prior, np.zeros(len(options), dtype=np.int64), config.alpha, budget)
        micros = space.clip(policy[index] + rng.standard_normal((budget, space.dim)) * space.sigma)
        simulated = yield from _simulate_grouped(game, state, options, index, micros, stats)
        pending.append(
            (
                j,
                options,
                prior,
                policy,
                index,
                micros,
                simulated,
            )
        )

    result: List[Optional[_SecondLevel]] = [None] * len(next_values.macros)
    if not pending:
        return result
    # One evaluator call for the s'' of every second-level search of the batch.
    merged = _Outcome(
        [s for p in pending for s in p[6].next_states],
        np.concatenate([p[6].rewards for p in pending]),
        np.concatenate([p[6].terminal for p in pending]),
    )
    best = (yield from _evaluate_next(game, evaluator, merged, stats, priors=False)).best
    values_all = merged.rewards + config.gamma * np.where(merged.terminal, 0.0, best)
    for n, (j, options, prior, policy, index, micros, out) in enumerate(pending):
        values = values_all[n * budget : (n + 1) * budget]
        sub_values = prior.copy()
        visited = np.zeros(len(options), dtype=bool)
        for a, v in zip(index, values):
            # Same rule as Tree.add_child: the first child replaces the prior, then max.
            sub_values[a] = v if not visited[a] else max(sub_values[a], v)
            visited[a] = True
        result[j] = _SecondLevel(
            options, prior, policy, index, micros, out, values, float(sub_values.max())
        )
    return result


def _attach_second_level(tree: Tree, child: int, state: Any, second: _SecondLevel) -> None:
    """Copy a kept trial's second-level search into the tree under ``child``."""
    node = tree.add_node(state, second.macros, second.prior, second.policy, parent_child=child)
    subs = tree.subs_of(node)
    for i, a in enumerate(second.macro_index):
        tree.add_child(
            int(subs[a]),
            second.micros[i],
            float(second.outcome.rewards[i]),
            bool(second.outcome.terminal[i]),
            float(second.values[i]),
            second.outcome.next_states[i],
        )


def _decide(
    game: MacroGame,
    evaluator: Evaluator,
    state: Any,
    macros: List[Any],
    tree: Tree,
    rule: RenewalRule,
    stopped_by: str,
    config: SearchConfig,
    robust_rng: Optional[np.random.Generator],  # None unless config.robust > 0
    stats: SearchStats,
):
    """The paper's self-play choice, plus the optional robust re-ranking (a generator of
    calls, like ``plan_steps``, returning the ``Decision``)."""
    space = game.micro_space
    values = tree.node_values(ROOT)
    best_macro = int(np.argmax(values))  # first maximum: lowest macro index on ties
    sub = int(tree.subs_of(ROOT)[best_macro])
    children = tree.children_of(sub)
    robust_children = np.zeros(0, dtype=np.int64)
    robust_values = np.zeros(0)
    replays: Optional[RobustReplays] = None

    if children.size == 0:
        # Only when the budget ran out before A* was tried (max_trials below the number of
        # macros): play the evaluator's mean micro, valued by the prior.
        child = NO_CHILD
        micro = space.clip(tree.sub_policy[sub])
        value = float(tree.sub_prior[sub])
    else:
        child = int(tree.sub_best_child[sub])
        value = float(tree.sub_value[sub])
        if config.robust > 0:
            pool = children
            if config.robust_across_macros:
                subs = tree.child_sub[: tree.num_children]
                pool = np.flatnonzero(np.isin(subs, tree.subs_of(ROOT)))
            # Best children first; a stable sort keeps the earlier child first on ties.
            order = np.argsort(-tree.child_value[pool], kind="stable")
            robust_children = pool[order[: config.robust_candidates]]
            if config.robust_across_macros:
                # Every tried macro competes with its best child, however it ranked.
                best = [
                    int(tree.sub_best_child[sb])
                    for sb in tree.subs_of(ROOT)
                    if tree.children_of(int(sb)).size
                ]
                extra = [c for c in best if c not in set(robust_children.tolist())]
                robust_children = np.concatenate([robust_children, np.array(extra, np.int64)])
            sub_macro = {int(sb): k for k, sb in enumerate(tree.subs_of(ROOT))}
            owners = np.array([sub_macro[int(tree.child_sub[c])] for c in robust_children])
            cand_micros = tree.child_micro[robust_children]
            draws = np.full(len(robust_children), config.robust, dtype=np.int64)
            means, replays = yield from _robust_round(
                game, evaluator, state, macros, owners, cand_micros, None, config, robust_rng, stats
            )
            alive = np.arange(len(robust_children))
            parts = [replays]
            for _ in range(config.robust_halving):
                if len(alive) <= 1:
                    break
                # The better half (rounded up) by mean so far; a stable sort keeps the earlier
                # candidate on ties.
                alive = alive[np.argsort(-means[alive], kind="stable")[: (len(alive) + 1) // 2]]
                more = int(draws[alive[0]])  # as many again as each has had
                part_means, part = yield from _robust_round(
                    game,
                    evaluator,
                    state,
                    macros,
                    owners[alive],
                    cand_micros[alive],
                    more,
                    config,
                    robust_rng,
                    stats,
                )
                means[alive] = (means[alive] * draws[alive] + part_means * more) / (
                    draws[alive] + more
                )
                draws[alive] += more
                parts.append(dataclasses.replace(part, candidate=alive[part.candidate]))
            if len(parts) > 1:
                replays = RobustReplays.concat(parts)
            robust_values = means
            pick = int(alive[np.argmax(robust_values[alive])])
            child = int(robust_children[pick])
            value = float(robust_values[pick])
            best_macro = int(owners[pick])
        micro = tree.child_micro[child].copy()

    has_child = child != NO_CHILD
    return Decision(
        state=state,
        macro_index=best_macro,
        macro=macros[best_macro],
        micro=micro,
        value=value,
        child=child,
        reward=float(tree.child_reward[child]) if has_child else float("nan"),
        next_state=tree.child_next_state[child] if has_child else None,
        terminal=bool(tree.child_terminal[child]) if has_child else False,
        macro_values=values.copy(),
        visit_counts=tree.node_visits(ROOT).copy(),
        num_trials=rule.l,
        refreshes=tuple(rule.refreshes),
        stopped_by=stopped_by,
        robust_children=robust_children,
        robust_values=robust_values,
        tree=tree.shrink(),
        stats=stats,
        robust_replays=replays,
    )


def _robust_round(
    game: Any,
    evaluator: Evaluator,
    state: Any,
    macros: Sequence[Any],
    owners: np.ndarray,
    candidates: np.ndarray,
    draws: Optional[int],
    config: SearchConfig,
    rng: np.random.Generator,
    stats: SearchStats,
):
    """One round of the robust replays: ``draws`` (``config.robust`` when None) noisy replays
    of each candidate micro ``[C, d]``, candidate ``i`` of macro ``macros[owners[i]]``.
    All candidates in one ``simulate_noisy_batch`` call where the game has it, else one
    ``simulate_noisy`` call per macro among them (ascending index). Returns (their mean values
    ``[C]``, the ``RobustReplays`` with candidate indices into this round's ``candidates``)."""
    if callable(getattr(game, "simulate_noisy_batch", None)):
        return (
            yield from _robust_values(
                game,
                evaluator,
                state,
                [macros[int(k)] for k in owners],
                candidates,
                config,
                rng,
                stats,
                per_row=True,
                draws=draws,
            )
        )
    values = np.zeros(len(candidates))
    parts = []
    for k in np.unique(owners):
        rows = owners == k
        micros = candidates[rows]
        values[rows], part = yield from _robust_values(
            game, evaluator, state, macros[int(k)], micros, config, rng, stats, draws=draws
        )
        # Candidate indices of ``part`` are local to ``rows``: map them back.
        where = np.flatnonzero(rows)
        parts.append(dataclasses.replace(part, candidate=where[part.candidate]))
    return values, RobustReplays.concat(parts)


def _robust_values(
    game: Any,
    evaluator: Evaluator,
    state: Any,
    macro: Any,
    candidates: np.ndarray,
    config: SearchConfig,
    rng: np.random.Generator,
    stats: SearchStats,
    per_row: bool = False,
    draws: Optional[int] = None,
):
    """Mean value of each candidate micro ``[C, d]`` over ``M`` noisy replays (``draws``, or
    ``config.robust`` when None).

    ``macro`` is the candidates' one macro, or with ``per_row`` a sequence of ``C`` macros
    (one per candidate) for a game with ``simulate_noisy_batch``.

    One ``simulate_noisy`` call on the ``C * M`` rows (each candidate repeated ``M`` times,
    the game drawing independent noise per row from one seed) and one ``evaluator.q`` call
    for their non-terminal outcomes; the value of a replay is ``r + gamma * max Q(s', .)``.
    Returns (float ``[C]``, the ``RobustReplays`` in row order).
    """
    draws = config.robust if draws is None else int(draws)
    rows = np.repeat(candidates, draws, axis=0)
    seed = int(rng.integers(0, 2**_SEED_BITS))
    stats.noisy_simulate_calls += 1
    if per_row:  # one macro per candidate: game.simulate_noisy_batch
        row_macros = [m for m in macro for _ in range(draws)]
        result = yield from call(game, "simulate_noisy_batch", state, row_macros, rows, seed)
        outcome = _check_outcome(result, len(rows), "simulate_noisy_batch")
    else:
        result = yield from call(game, "simulate_noisy", state, macro, rows, seed)
        outcome = _check_outcome(result, len(rows), "simulate_noisy")
    best = (yield from _evaluate_next(game, evaluator, outcome, stats, priors=False)).best
    values = outcome.rewards + config.gamma * np.where(outcome.terminal, 0.0, best)
    replays = RobustReplays(
        candidate=np.repeat(np.arange(len(candidates), dtype=np.int64), draws),
        reward=np.asarray(outcome.rewards, np.float64),
        terminal=np.asarray(outcome.terminal, bool),
        value=values,
        next_state=list(outcome.next_states),
    )
    return values.reshape(len(candidates), draws).mean(axis=1), replays
