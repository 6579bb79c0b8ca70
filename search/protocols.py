"""The two interfaces a user implements to plug a game into the search.

Conventions used throughout the package:

* ``d`` is the number of micro-action dimensions, ``K`` the number of micros in one
  ``simulate`` call, ``|Omega(s)|`` the number of macros available in state ``s``.
* States and macros are opaque: the library only stores them and hands them back to the
  game or the evaluator. A macro is whatever ``MacroGame.macros`` returns (an aiming path,
  a pocket id, a route name ...).
* Values follow the paper's scale: rewards and Q values are meant to lie in ``[-1, 1]``
  (that is why the renewal rule starts from ``Q* = -1``; see ``SearchConfig.q_star_init``).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol, Sequence, Tuple, runtime_checkable

import numpy as np

#: What ``simulate`` returns: ``(next_states, rewards, terminal)`` with
#: ``next_states`` a sequence of ``K`` opaque states, ``rewards`` float ``[K]`` and
#: ``terminal`` bool ``[K]``.
SimulateResult = Tuple[Sequence[Any], np.ndarray, np.ndarray]


@dataclasses.dataclass(frozen=True)
class MicroSpace:
    """The box the micro actions live in, and how widely the search explores it.

    It lives on the game (``MacroGame.micro_space``) because the bounds are physical limits
    of the game (e.g. the cue's top speed), not a tuning knob of the search. Every proposed
    micro is ``clip(pi(s, A) + sigma * N(0, I), low, high)``; the planner calls
    ``clip(micros, out=micros)``, so a subclass that overrides ``clip`` keeps ``out``.

    Attributes:
        low: float ``[d]``, lower bound of each micro dimension (not NaN; ``-inf`` leaves it open).
        high: float ``[d]``, upper bound of each micro dimension (``high >= low``).
        sigma: float ``[d]``, standard deviation of the Gaussian exploration noise added to
            the policy's mean micro, per dimension (``>= 0``; ``0`` freezes that dimension).
    """

    low: np.ndarray  # [d]
    high: np.ndarray  # [d]
    sigma: np.ndarray  # [d]

    def __post_init__(self) -> None:
        # Freeze copies as float arrays so that a caller mutating its own list cannot
        # change the space under a running search.
        for name in ("low", "high", "sigma"):
            value = np.array(getattr(self, name), dtype=np.float64)
            if value.ndim != 1:
                raise ValueError(f"MicroSpace.{name} must be 1-D [d], got shape {value.shape}")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if not (self.low.shape == self.high.shape == self.sigma.shape):
            raise ValueError(
                "MicroSpace.low, high and sigma must share one shape [d], got "
                f"{self.low.shape}, {self.high.shape}, {self.sigma.shape}"
            )
        if self.low.shape[0] == 0:
            raise ValueError("MicroSpace needs at least one dimension")
        if np.isnan(self.low).any() or np.isnan(self.high).any():
            raise ValueError(
                "MicroSpace.low and high must be numbers, not NaN (inf leaves a side open)"
            )
        if np.any(self.high < self.low):
            raise ValueError("MicroSpace.high must be >= low in every dimension")
        if np.any(self.sigma < 0) or not np.all(np.isfinite(self.sigma)):
            raise ValueError("MicroSpace.sigma must be finite and >= 0")

    @property
    def dim(self) -> int:
        """``d``, the number of micro dimensions."""
        return int(self.low.shape[0])

    def clip(self, micros: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Clip micros ``[..., d]`` into ``[low, high]``: a new array, or into ``out``."""
        # np.minimum / np.maximum: np.clip's dispatch costs more than the clipping here.
        return np.minimum(np.maximum(micros, self.low, out=out), self.high, out=out)


@runtime_checkable
class MacroGame(Protocol):
    """A game with discrete macro actions refined by continuous micro actions.

    Attributes:
        micro_space: the bounds and exploration scales of the micros (see ``MicroSpace``).
    """

    micro_space: MicroSpace

    def macros(self, state: Any) -> Sequence[Any]:
        """The macro actions ``Omega(state)`` available in ``state`` (may be empty only for
        states the game also reports as terminal). Their order is their index everywhere in
        the search record, and ties are broken towards the lowest index. A Sequence is kept
        as it is (a lazy one stays unbuilt unless the evaluator reads it) and handed to the
        evaluator; another iterable is made a list. The search does not modify it, and the
        evaluator must not either."""
        ...

    def simulate(self, state: Any, macro: Any, micros: np.ndarray) -> SimulateResult:
        """Play ``macro`` refined by each row of ``micros`` from ``state``.

        Args:
            state: the state to play from.
            macro: one element of ``self.macros(state)``.
            micros: float ``[K, d]``, already clipped to ``micro_space``.

        Returns:
            ``(next_states, rewards, terminal)``: a sequence of ``K`` states, float ``[K]``
            rewards and bool ``[K]`` terminal flags, row ``i`` being the outcome of
            ``micros[i]``. The search calls this once per macro per batch (or, when the game
            also has ``simulate_batch``, not at all), so vectorise it. The search keeps the
            returned list of states: return a new one each call.
        """
        ...


@runtime_checkable
class BatchMacroGame(MacroGame, Protocol):
    """A ``MacroGame`` that can play a batch whose rows use different macros in one call.

    Optional. When a game has ``simulate_batch`` the search simulates each batch of ``K``
    trials in ONE call instead of one ``simulate`` call per distinct macro; a game whose
    simulation is a kernel launch (nine-ball: one ``simulate_shots`` call) pays its launch and
    bookkeeping cost once per batch. A deterministic game must give the same outcomes as
    ``simulate`` row by row, so that a plan does not depend on which one the search used (the
    tests check this). A game whose ``simulate`` is itself noisy may draw that noise per batch
    rather than per macro group: the outcomes are then other, equally valid, samples.
    """

    def simulate_batch(
        self, state: Any, macros: Sequence[Any], micros: np.ndarray
    ) -> SimulateResult:
        """Row ``i`` plays ``macros[i]`` (``K`` macros of ``self.macros(state)``, repeats
        allowed) refined by ``micros[i]``; returns what ``simulate`` would, row by row."""
        ...


@runtime_checkable
class NoisyMacroGame(MacroGame, Protocol):
    """A ``MacroGame`` that can also replay micros under execution noise.

    Needed only by the ``robust`` option (``SearchConfig.robust > 0``). ``simulate`` is what
    the search imagines (deterministic, or noisy if the game chooses); ``simulate_noisy`` is
    the game's own model of how a shot deviates when really played.
    """

    def simulate_noisy(
        self, state: Any, macro: Any, micros: np.ndarray, seed: int
    ) -> SimulateResult:
        """Like ``simulate`` but each row is executed with the game's execution noise.

        The noise of every row must be independent of the other rows and a deterministic
        function of ``seed`` (so that a seeded search stays reproducible). The search passes
        the same micro several times in one call to average over noise draws.
        """
        ...

    # Optional, as ``simulate_batch`` is for ``simulate``: when the game has
    # ``simulate_noisy_batch(state, macros, micros, seed)`` (row ``i`` plays ``macros[i]``)
    # the robust replays of every candidate, whatever its macro, are one call.


@runtime_checkable
class Evaluator(Protocol):
    """The learned (or heuristic) critic ``Q(s, A)`` and actor ``pi(s, A)`` of the paper."""

    def q(self, states: Sequence[Any], macros_per_state: Sequence[Sequence[Any]]) -> list:
        """Batched macro values.

        Args:
            states: ``B`` states.
            macros_per_state: ``B`` sequences, the ``i``-th being ``game.macros(states[i])``.

        Returns:
            ``B`` 1-D float arrays, the ``i``-th of shape ``[len(macros_per_state[i])]``,
            holding ``Q(states[i], A)`` for each of its macros.
        """
        ...

    def policy(self, state: Any, macros: Sequence[Any]) -> np.ndarray:
        """Mean micro ``pi(state, A)`` for each macro: float ``[len(macros), d]``.

        Means outside ``micro_space`` are allowed; proposals are clipped after the noise.
        """
        ...

    # Optional: ``best_q(states, macros_per_state)``, ``B`` floats ``max_A Q(states[i], A)``.
    # Where the search needs only a next state's best value (its trials without a second-level
    # search, the second level's own next states, the noisy replays) it calls ``best_q`` when
    # the evaluator has one, ``q`` otherwise: an evaluator that knows a state's value without
    # valuing each macro (a learned V(s), say) saves the per-macro work there.
