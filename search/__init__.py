"""Macro/micro tree search for continuous-action games with discrete options.

A standalone (numpy-only) implementation of the search of Chen & Li, "Macro and Micro
Reinforcement Learning for Playing Nine-ball Pool" (§III-C, Algorithm 1). Plug a game in by
implementing ``MacroGame`` (and ``NoisyMacroGame`` for the robust option) and an
``Evaluator``; call ``plan``. See docs/search.md.
"""

from search.config import STOPPING_ANYTIME, STOPPING_TTEST, SearchConfig
from search.planner import (
    STOPPED_BY_MAX_TRIALS,
    STOPPED_BY_RENEWAL,
    Decision,
    SearchStats,
    Trials,
    plan,
)
from search.protocols import BatchMacroGame, Evaluator, MacroGame, MicroSpace, NoisyMacroGame
from search.renewal import RenewalRule, Verdict, anytime_margin, ttest_margin
from search.select import select_batch, select_macro, ucb_scores
from search.tree import NO_CHILD, NO_PARENT, NOT_A_TRIAL, ROOT, UNEXPANDED, Tree

__all__ = [
    "BatchMacroGame",
    "Decision",
    "Evaluator",
    "MacroGame",
    "MicroSpace",
    "NO_CHILD",
    "NO_PARENT",
    "NOT_A_TRIAL",
    "NoisyMacroGame",
    "ROOT",
    "RenewalRule",
    "STOPPED_BY_MAX_TRIALS",
    "STOPPED_BY_RENEWAL",
    "STOPPING_ANYTIME",
    "STOPPING_TTEST",
    "SearchConfig",
    "SearchStats",
    "Trials",
    "Tree",
    "UNEXPANDED",
    "Verdict",
    "anytime_margin",
    "plan",
    "select_batch",
    "select_macro",
    "ttest_margin",
    "ucb_scores",
]
