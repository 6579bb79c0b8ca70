"""``SearchConfig``: every knob of the search in one dataclass.

The defaults are the paper's (Chen & Li, "Macro and Micro Reinforcement Learning for Playing
Nine-ball Pool", §III-C, "Training details"); every option beyond the paper is off by default.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Optional

import numpy as np

#: ``SearchConfig.stopping`` value for the paper's repeated t-test refresh rule.
STOPPING_TTEST = "ttest"
#: ``SearchConfig.stopping`` value for the anytime-valid (confidence-sequence) refresh rule.
STOPPING_ANYTIME = "anytime"
_STOPPING_RULES = (STOPPING_TTEST, STOPPING_ANYTIME)


@dataclasses.dataclass(frozen=True)
class SearchConfig:
    """Configuration of ``plan``. All fields have the paper's defaults or are off."""

    # --- The paper's hyper-parameters -------------------------------------------------
    #: Weight of exploitation in the macro select rule
    #: ``alpha * Q(s, A) + (1 - alpha) * sqrt(sum_A N(s, A) / N(s, A))``; paper: 0.95.
    alpha: float = 0.95
    #: Discount of the continuation value: a trial's value is
    #: ``r + gamma * max_A' Q(s', A')`` (no continuation when terminal); paper: 0.95.
    gamma: float = 0.95
    #: MAXSTEPS of Algorithm 1: the search stops once ``l - l* > max_steps`` trials have
    #: passed since the last refresh without a new refresh; paper: 200.
    max_steps: int = 200
    #: The ``2`` of Algorithm 1's refresh test ``Q - Q* > 2 * SD / sqrt(l - l*)``.
    t_multiplier: float = 2.0
    #: Initial record ``Q*`` of Algorithm 1 (the paper's ``-1``, the lowest reward).
    q_star_init: float = -1.0

    # --- Batching ---------------------------------------------------------------------
    #: ``K``: trials proposed (and simulated, one ``simulate`` call per macro) per step.
    #: The paper is ``K = 1``. Trials are fed to the renewal rule in proposal order and
    #: those simulated after the stopping trial are discarded, so the stopping rule is the
    #: paper's at any ``K`` (only the macro choices inside a batch see stale values).
    batch_size: int = 1
    #: Safety cap on the number of trials (``None``: no cap, the paper's rule alone decides;
    #: it stops with probability one because every refresh needs a strictly larger value).
    max_trials: Optional[int] = None

    # --- Option: anytime-valid refresh rule -------------------------------------------
    #: ``"ttest"`` (the paper) or ``"anytime"``: replace the margin
    #: ``t_multiplier * SD / sqrt(n)`` by a normal-mixture confidence-sequence radius
    #: (see ``search.renewal.anytime_margin``), valid uniformly over ``n``.
    stopping: str = STOPPING_TTEST
    #: Error level of the anytime confidence sequence (only with ``stopping="anytime"``).
    anytime_alpha: float = 0.05
    #: Mixture precision ``rho`` of the anytime boundary, in units of the variance; it sets
    #: the ``n`` around which the boundary is tightest (only with ``stopping="anytime"``).
    anytime_rho: float = 1.0

    # --- Option: robust final choice --------------------------------------------------
    #: ``M`` noise draws used to re-simulate the best candidates of ``A*`` with
    #: ``game.simulate_noisy`` and rank them by their mean value; ``0`` turns it off.
    robust: int = 0
    #: How many of ``A*``'s best children are re-simulated when ``robust > 0``.
    robust_candidates: int = 4
    #: With ``robust > 0``: take the ``robust_candidates`` best children over ALL root
    #: sub-nodes, not only ``A*``'s, plus the best child of every tried macro, so the replays
    #: can also change the macro (a hard shot whose perfect trial looked best loses to an
    #: easier one once noise is replayed).
    robust_across_macros: bool = False
    #: With ``robust > 0``: rounds of successive halving after the first replays. Each round
    #: keeps the better half of the candidates still in (by their mean so far; rounded up)
    #: and gives each as many more replays as it has had, so that after ``h`` rounds the few
    #: left have ``robust * 2**h`` each; the choice is the best of those left. Precision goes
    #: where the choice is made for a fraction of the replays that ``robust * 2**h`` for
    #: every candidate would cost. ``0``: one round (every candidate ``robust`` replays).
    robust_halving: int = 0

    # --- Option: try the policy itself first ------------------------------------------
    #: ``True``: the first trial of each root sub-node plays ``pi(s, A)`` exactly (no
    #: exploration noise); later trials explore as the paper. Off: every trial is
    #: ``pi + delta`` (the paper). Worth it in deterministic games where ``pi`` may already be
    #: a needle-exact answer (a shot found by simulation) that Gaussian trials would miss.
    mean_first: bool = False

    # --- Option: second-level search --------------------------------------------------
    #: ``1``: a trial's continuation is ``max_A' Q(s', A')`` (the paper). ``2``: it is the
    #: value of a small fixed-budget search at ``s'`` (see ``depth2_trials``).
    depth: int = 1
    #: Trials of the second-level search at each non-terminal ``s'`` (only with
    #: ``depth=2``); one batched round, so each root trial costs at most this many extra
    #: simulated rows, one evaluator ``q`` call per batch and one ``policy`` call per ``s'``.
    depth2_trials: int = 8

    def __post_init__(self) -> None:
        self._check_types()
        if not 0.0 <= self.alpha <= 1.0:
            raise ValueError(f"alpha must be in [0, 1], got {self.alpha}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        if self.max_steps < 0:
            raise ValueError(f"max_steps must be >= 0, got {self.max_steps}")
        if self.t_multiplier < 0:  # finite, as every number field (_check_types)
            raise ValueError(f"t_multiplier must be >= 0, got {self.t_multiplier}")
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size}")
        if self.max_trials is not None and self.max_trials < 1:
            raise ValueError(f"max_trials must be None or >= 1, got {self.max_trials}")
        if self.stopping not in _STOPPING_RULES:
            raise ValueError(f"stopping must be one of {_STOPPING_RULES}, got {self.stopping!r}")
        if not 0.0 < self.anytime_alpha < 1.0:
            raise ValueError(f"anytime_alpha must be in (0, 1), got {self.anytime_alpha}")
        if not self.anytime_rho > 0.0:
            raise ValueError(f"anytime_rho must be > 0, got {self.anytime_rho}")
        if self.robust < 0:
            raise ValueError(f"robust must be >= 0, got {self.robust}")
        if self.robust_candidates < 1:
            raise ValueError(f"robust_candidates must be >= 1, got {self.robust_candidates}")
        if self.robust_halving < 0:
            raise ValueError(f"robust_halving must be >= 0, got {self.robust_halving}")
        if self.depth not in (1, 2):
            raise ValueError(f"depth must be 1 or 2, got {self.depth}")
        if self.depth2_trials < 1:
            raise ValueError(f"depth2_trials must be >= 1, got {self.depth2_trials}")

    def _check_types(self) -> None:
        """A wrong type is a ``TypeError`` naming the field, before any range is compared (a
        float count would fail deep inside a search, or be truncated; a string flag would
        count as on)."""
        for name in _INTEGERS:
            value = getattr(self, name)
            if value is None and name == "max_trials":
                continue
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
                allowed = "an integer or None" if name == "max_trials" else "an integer"
                raise TypeError(f"SearchConfig.{name} must be {allowed}, not {value!r}")
        for name in _REALS:
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
                raise TypeError(f"SearchConfig.{name} must be a number, not {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"SearchConfig.{name} must be finite, not {value!r}")
        for name in _FLAGS:
            value = getattr(self, name)
            if not isinstance(value, (bool, np.bool_)):
                raise TypeError(f"SearchConfig.{name} must be True or False, not {value!r}")
        if not isinstance(self.stopping, str):
            raise TypeError(f"SearchConfig.stopping must be a string, not {self.stopping!r}")


_INTEGERS = (
    "max_steps",
    "batch_size",
    "max_trials",
    "robust",
    "robust_candidates",
    "robust_halving",
    "depth",
    "depth2_trials",
)
_REALS = ("alpha", "gamma", "t_multiplier", "q_star_init", "anytime_alpha", "anytime_rho")
_FLAGS = ("robust_across_macros", "mean_first")
