"""Macro/micro tree search for continuous-action games with discrete options.

A standalone (numpy-only) implementation of the search of Chen & Li, "Macro and Micro
Reinforcement Learning for Playing Nine-ball Pool" (§III-C, Algorithm 1). Plug a game in by
implementing ``MacroGame`` (``BatchMacroGame`` to simulate rows of several macros in one call,
``NoisyMacroGame`` for the robust option) and an ``Evaluator``; call ``plan``, or
``plan_batch`` for many roots side by side (their calls merged: ``search.batch``). See
docs/search.md. These eighteen names are the public API; the modules behind them (``batch``,
``config``, ``planner``, ``protocols``, ``renewal``, ``select``, ``tree``) hold the rest.
"""

from search.batch import Call, run_batch, run_steps
from search.config import SearchConfig
from search.planner import (
    Decision,
    RobustReplays,
    SearchStats,
    Trials,
    plan,
    plan_batch,
    plan_steps,
)
from search.protocols import BatchMacroGame, Evaluator, MacroGame, MicroSpace, NoisyMacroGame
from search.renewal import RenewalRule
from search.tree import Tree

__all__ = [
    "plan",
    "plan_batch",
    "plan_steps",
    "run_steps",
    "run_batch",
    "Call",
    "SearchConfig",
    "Decision",
    "SearchStats",
    "Trials",
    "RobustReplays",
    "MacroGame",
    "BatchMacroGame",
    "NoisyMacroGame",
    "Evaluator",
    "MicroSpace",
    "RenewalRule",
    "Tree",
]
