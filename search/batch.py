"""Searches as generators of calls, and running many of them side by side.

A search written as a generator (``search.plan_steps``) does not call the game or the
evaluator itself: it yields a ``Call`` (target, method name, arguments), is sent the result,
and finally returns its answer. ``run_steps`` runs one such generator, making each call as it
comes: the same as calling directly. ``run_batch`` runs many of them in rounds: each round,
every unfinished generator has one pending call, and calls that can be merged are made as one:

- ``q`` calls on the same evaluator object: one ``evaluator.q`` over all their states (the
  ``Evaluator`` protocol is batched already);
- ``policy`` calls on the same evaluator object, when it has
  ``policy_batch(states, macros_per_state)`` (a list of the ``policy`` results);
- the game's simulations (``simulate``, ``simulate_batch``, ``simulate_noisy``,
  ``simulate_noisy_batch``) of games that declare they can be merged: a ``merge_key``
  attribute that is not None (games with equal keys can share a call) and a method
  ``simulate_merged(calls)`` taking a list of ``(game, method, args)`` and returning their
  results in order, each what ``getattr(game, method)(*args)`` would have returned.

Everything else is called one by one, in generator order. Each generator sees exactly the
results it would see alone, so a deterministic game and evaluator give the same answers run
side by side as one by one; what the batch changes is the number and size of the calls (a
kernel launch or a network pass for many roots at once). numpy only, like the rest of the
library.
"""

from __future__ import annotations

import collections.abc
from typing import Any, Dict, Iterable, List, NamedTuple, Optional, Tuple

#: The game methods ``run_batch`` may merge (``merge_key`` / ``simulate_merged``).
MERGEABLE_GAME_METHODS = frozenset(
    ("simulate", "simulate_batch", "simulate_noisy", "simulate_noisy_batch")
)


class Call(NamedTuple):
    """One call a search asks for: ``getattr(target, method)(*args)``."""

    target: Any
    method: str
    args: Tuple[Any, ...]


def call(target: Any, method: str, *args: Any):
    """Inside a search generator: ``result = yield from call(target, method, *args)``."""
    return (yield Call(target, method, args))


def run_steps(steps: collections.abc.Generator) -> Any:
    """Run one search generator, making each call directly; returns what it returns."""
    try:
        request = next(steps)
        while True:
            request = steps.send(getattr(request.target, request.method)(*request.args))
    except StopIteration as done:
        return done.value


def run_batch(steps: Iterable[collections.abc.Generator], window: Optional[int] = None) -> list:
    """Run search generators side by side, merging each round's calls where possible (see the
    module's docstring); returns their results in input order.

    ``window``: at most this many generators in flight; the next one starts when one finishes
    (``steps`` may then be a lazy iterable, e.g. one generator per game). None: all at once.
    """
    if window is not None and window < 1:
        raise ValueError(f"run_batch window must be at least 1, not {window}")
    source = iter(steps)
    results: Dict[int, Any] = {}
    live: Dict[int, collections.abc.Generator] = {}
    pending: Dict[int, Call] = {}
    started = 0

    def advance(i: int, value: Any, first: bool = False) -> None:
        gen = live[i]
        try:
            request = next(gen) if first else gen.send(value)
        except StopIteration as done:
            results[i] = done.value
            del live[i]
            return
        if not isinstance(request, Call):
            raise TypeError(f"a search generator yielded {type(request).__name__}, not a Call")
        pending[i] = request

    def start_more() -> None:
        nonlocal started
        while window is None or len(live) < window:
            gen = next(source, None)
            if gen is None:
                return
            if not isinstance(gen, collections.abc.Generator):
                raise TypeError(
                    f"run_batch runs search generators (search.plan_steps(...)), not "
                    f"{type(gen).__name__}"
                )
            i, started = started, started + 1
            live[i] = gen
            advance(i, None, first=True)

    start_more()
    while pending:
        calls = sorted(pending.items())
        pending.clear()
        for i, value in _make_calls(calls):
            advance(i, value)
        start_more()
    return [results[i] for i in range(started)]


def _group_key(request: Call) -> Optional[tuple]:
    """What a call may be merged with, or None for a call made alone."""
    target, method = request.target, request.method
    if method in ("q", "best_q"):
        return (method, id(target))
    if method == "policy" and callable(getattr(target, "policy_batch", None)):
        return ("policy", id(target))
    if method in MERGEABLE_GAME_METHODS:
        key = getattr(target, "merge_key", None)
        if key is not None and callable(getattr(target, "simulate_merged", None)):
            return ("game", type(target), key)
    return None


def _make_calls(calls: List[Tuple[int, Call]]) -> List[Tuple[int, Any]]:
    """The results of ``calls`` (index, Call) made with merging, groups in the order of their
    first call."""
    groups: Dict[Any, List[Tuple[int, Call]]] = {}
    for i, request in calls:
        key = _group_key(request)
        groups.setdefault(("alone", i) if key is None else key, []).append((i, request))
    out: List[Tuple[int, Any]] = []
    for key, members in groups.items():
        if len(members) == 1:
            i, request = members[0]
            out.append((i, getattr(request.target, request.method)(*request.args)))
        elif key[0] in ("q", "best_q"):
            out += _merged_q(members, key[0])
        elif key[0] == "policy":
            got = members[0][1].target.policy_batch(
                [r.args[0] for _, r in members], [r.args[1] for _, r in members]
            )
            got = _exactly(got, len(members), "evaluator.policy_batch", "calls")
            out += [(i, value) for (i, _), value in zip(members, got)]
        else:
            got = members[0][1].target.simulate_merged(
                [(r.target, r.method, r.args) for _, r in members]
            )
            got = _exactly(got, len(members), "game.simulate_merged", "calls")
            out += [(i, value) for (i, _), value in zip(members, got)]
    return out


def _merged_q(members: List[Tuple[int, Call]], method: str = "q") -> List[Tuple[int, Any]]:
    """One ``evaluator.q`` (or ``best_q``) over the states of every member call, split back
    per call."""
    target = members[0][1].target
    states: List[Any] = []
    macros: List[Any] = []
    for _, request in members:
        states += list(request.args[0])
        macros += list(request.args[1])
    got = getattr(target, method)(states, macros)
    values = _exactly(got, len(states), f"evaluator.{method}", "states")
    out, start = [], 0
    for i, request in members:
        n = len(request.args[0])
        out.append((i, values[start : start + n]))
        start += n
    return out


def _exactly(results: Any, n: int, what: str, per: str) -> list:
    results = list(results)
    if len(results) != n:
        raise ValueError(f"{what} returned {len(results)} results for {n} {per}")
    return results


__all__ = ["Call", "call", "run_steps", "run_batch", "MERGEABLE_GAME_METHODS"]
