"""The renewal exploration rule of the paper (Chen & Li, Algorithm 1), fed one value at a time.

Algorithm 1 (as implemented here)::

    Q* = q_star_init (-1), l = l* = 0
    for each trial value Q (in trial order):
        l += 1
        n = l - l*                       # trials since the last refresh, this one included
        if Q - Q* > margin(SD({Q_i : l* < i <= l}), n):
            Q* = Q; l* = l               # REFRESH
        elif n > max_steps:
            stop                         # STOP (this trial is the last one of the search)
        else:
            continue                     # CONTINUE

``margin`` is the paper's ``t_multiplier * SD / sqrt(n)`` (``t_multiplier = 2``), or, with
``stopping="anytime"``, the normal-mixture confidence-sequence radius ``anytime_margin``.

Where the paper is silent:

* SD is the sample standard deviation (``ddof = 1``, the t-test's) of the window
  ``{Q_i : l* < i <= l}``, which includes the current value. A window of one value has no
  spread: its SD is defined as ``0``, so the first trial after a refresh (and the very first
  trial) refreshes as soon as ``Q > Q*`` strictly.
* The comparison is strict (``>``), so an equal value never refreshes.
* The stopping trial is counted: the search has ``l`` trials when the rule says STOP.
"""

from __future__ import annotations

import enum
import math
from typing import Iterable, List, Optional, Tuple

from search.config import STOPPING_ANYTIME, STOPPING_TTEST, SearchConfig


class RenewalStep(enum.Enum):
    """What the renewal rule says after a trial value."""

    CONTINUE = "continue"
    REFRESH = "refresh"
    STOP = "stop"


def ttest_margin(sd: float, n: int, t_multiplier: float = 2.0) -> float:
    """The paper's refresh margin ``t_multiplier * SD / sqrt(n)`` (Algorithm 1); infinite
    before any value (``n < 1``)."""
    if n < 1:
        return math.inf
    return t_multiplier * sd / math.sqrt(n)


def anytime_margin(sd: float, n: int, alpha: float = 0.05, rho: float = 1.0) -> float:
    """Time-uniform radius for the mean of ``n`` values of standard deviation ``sd``.

    ``sd * sqrt((n + rho) * ln((n + rho) / (rho * alpha**2))) / n``

    Source: Robbins' normal-mixture boundary (H. Robbins, "Statistical methods related to
    the law of the iterated logarithm", Ann. Math. Statist. 41, 1970), in the form of
    S. R. Howard, A. Ramdas, J. McAuliffe, J. Sekhon, "Time-uniform, nonparametric,
    nonasymptotic confidence sequences", Ann. Statist. 49, 2021 (normal mixture). Derivation:
    for i.i.d. ``sd``-sub-Gaussian ``X_i`` with mean ``mu``, ``S_n = sum (X_i - mu)``, the
    mixture over ``lambda ~ N(0, 1/(rho sd^2))`` of the supermartingales
    ``exp(lambda S_n - lambda^2 n sd^2 / 2)`` equals
    ``sqrt(rho / (n + rho)) exp(S_n^2 / (2 sd^2 (n + rho)))``; Ville's inequality bounds the
    chance that it ever exceeds ``1 / alpha`` by ``alpha``, which is the event
    ``|S_n| / n >= anytime_margin(sd, n)``.

    Guarantee (known ``sd``): ``P(exists n >= 1 : |mean_n - mu| >= margin_n) <= alpha``,
    uniformly over all ``n`` -- unlike the fixed-``n`` margin ``2 sd / sqrt(n)`` that
    the repeated t-test applies at every step, which a zero-drift walk crosses infinitely
    often (law of the iterated logarithm). For ``alpha <= exp(-2)`` it is larger than
    ``2 sd / sqrt(n)`` at every ``n``, so it refreshes less and the search stops sooner.

    Infinite before any value (``n < 1``). The logarithm is taken as ``ln((n + rho) / rho) -
    2 ln(alpha)``, so an ``alpha`` whose square underflows (1e-200) still gives its margin.
    """
    if n < 1:
        return math.inf
    log_term = math.log((n + rho) / rho) - 2.0 * math.log(alpha)
    return sd * math.sqrt((n + rho) * log_term) / n


class RenewalRule:
    """State of Algorithm 1. Feed it trial values in trial order: one with ``update``, a
    batch with ``feed``.

    Attributes:
        l: trials seen so far (the paper's ``l``).
        l_star: trial index of the last refresh (the paper's ``l*``; 0 before any).
        q_star: value of the last refresh (the paper's ``Q*``).
        refreshes: 1-based trial indices at which the rule refreshed, in order.
        stop_trial: 1-based index of the trial at which it said STOP, else ``None``.
    """

    def __init__(
        self,
        max_steps: int = 200,
        t_multiplier: float = 2.0,
        q_star_init: float = -1.0,
        stopping: str = STOPPING_TTEST,
        anytime_alpha: float = 0.05,
        anytime_rho: float = 1.0,
    ) -> None:
        if stopping not in (STOPPING_TTEST, STOPPING_ANYTIME):
            raise ValueError(f"unknown stopping rule {stopping!r}")
        self.max_steps = int(max_steps)
        self.t_multiplier = float(t_multiplier)
        self.stopping = stopping
        self.anytime_alpha = float(anytime_alpha)
        self.anytime_rho = float(anytime_rho)
        self.l = 0
        self.l_star = 0
        self.q_star = float(q_star_init)
        self.refreshes: List[int] = []
        self.stop_trial: Optional[int] = None
        # Running mean and sum of squared deviations (Welford) of the window
        # {Q_i : l* < i <= l}, so each update is O(1) however long the window.
        self._mean = 0.0
        self._m2 = 0.0

    @classmethod
    def from_config(cls, config: SearchConfig) -> "RenewalRule":
        """A fresh rule with the thresholds of ``config``."""
        return cls(
            max_steps=config.max_steps,
            t_multiplier=config.t_multiplier,
            q_star_init=config.q_star_init,
            stopping=config.stopping,
            anytime_alpha=config.anytime_alpha,
            anytime_rho=config.anytime_rho,
        )

    @property
    def window_size(self) -> int:
        """``l - l*``: trials since the last refresh."""
        return self.l - self.l_star

    @property
    def window_sd(self) -> float:
        """Sample SD (``ddof=1``) of the window; 0 for a window of fewer than two values."""
        return _sample_sd(self._m2, self.window_size)

    def margin(self, sd: float, n: int) -> float:
        """Margin the value must beat ``Q*`` by, for window SD ``sd`` and size ``n``."""
        if self.stopping == STOPPING_ANYTIME:
            return anytime_margin(sd, n, self.anytime_alpha, self.anytime_rho)
        return ttest_margin(sd, n, self.t_multiplier)

    def update(self, q: float) -> RenewalStep:
        """Feed the value of trial ``l + 1``; returns what Algorithm 1 does next."""
        return self.feed((q,))[1]

    def feed(self, values: Iterable[float]) -> Tuple[int, RenewalStep]:
        """Feed trial values in order, as ``update`` one by one, until the rule says STOP.

        Returns ``(used, verdict)``: how many values were taken (all of them, or up to and
        including the stopping one) and the verdict on the last one taken. One loop on
        local floats: at K = 64 the planner feeds a whole batch per call.
        """
        if self.stop_trial is not None:
            raise RuntimeError("the renewal rule already stopped")
        l, l_star, q_star, mean, m2 = self.l, self.l_star, self.q_star, self._mean, self._m2
        margin, max_steps, isfinite, sqrt = self.margin, self.max_steps, math.isfinite, math.sqrt
        # _sample_sd and the paper's t-test margin inline (the same expressions as those
        # functions, so the same doubles): two calls per value cost more than the arithmetic.
        # Only when they are the module's own: a margin overridden (by a subclass or on the
        # instance) or a function replaced is called as before.
        inline = (
            self.stopping == STOPPING_TTEST
            and getattr(margin, "__func__", None) is RenewalRule.margin
            and (ttest_margin, _sample_sd) == _INLINED
        )
        t_multiplier = self.t_multiplier if inline else None
        verdict, used = RenewalStep.CONTINUE, 0
        try:
            for q in values:
                q = float(q)
                if not isfinite(q):
                    raise ValueError(f"trial values must be finite, got {q}")
                l += 1
                used += 1
                n = l - l_star
                delta = q - mean
                mean += delta / n
                m2 += delta * (q - mean)
                if t_multiplier is None:
                    bound = margin(_sample_sd(m2, n), n)
                else:
                    sd = sqrt(max(m2, 0.0) / (n - 1)) if n > 1 else 0.0
                    bound = t_multiplier * sd / sqrt(n)
                if q - q_star > bound:
                    q_star, l_star = q, l
                    self.refreshes.append(l)
                    # The new window {Q_i : l* < i <= l} is empty.
                    mean = m2 = 0.0
                    verdict = RenewalStep.REFRESH
                elif n > max_steps:
                    self.stop_trial = l
                    verdict = RenewalStep.STOP
                    break
                else:
                    verdict = RenewalStep.CONTINUE
        finally:
            # Also on a bad value: the rule holds the trials before it.
            self.l, self.l_star, self.q_star, self._mean, self._m2 = l, l_star, q_star, mean, m2
        return used, verdict


def _sample_sd(m2: float, n: int) -> float:
    """Sample SD (``ddof=1``) of ``n`` values with squared-deviation sum ``m2``; 0 if n < 2."""
    if n < 2:
        return 0.0
    return math.sqrt(max(m2, 0.0) / (n - 1))


#: What RenewalRule.feed computes inline when these are still the module's functions.
_INLINED = (ttest_margin, _sample_sd)
