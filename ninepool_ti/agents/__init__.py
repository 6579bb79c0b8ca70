"""Players: an agent has ``decide(state, table, rng) -> Choice`` and ``place(state, table,
rng) -> xy`` (ball in hand). Looked up by name or spec: ``make_agent("mcts:robust=64")``.

Built in: ``random`` (the floor), ``greedy`` (one ply on the batched shot API), ``mcts`` (the
planner with the heuristic evaluator). ``rl`` comes from ``learn`` through the registry's
entry-point group.
"""

from ninepool_ti.agents import greedy, planner, random  # noqa: F401  (they register themselves)
from ninepool_ti.agents.base import Agent, Choice
from ninepool_ti.agents.planner import (
    NOISY_HALVING,
    NOISY_PLACEMENT,
    MCTSAgent,
    PlannerAgent,
    for_noise,
    halving_for,
    placement_for,
)
from ninepool_ti.agents.registry import (
    get_agent,
    make_agent,
    names,
    parse_spec,
    register,
)

__all__ = [
    "Agent",
    "Choice",
    "PlannerAgent",
    "MCTSAgent",
    "for_noise",
    "halving_for",
    "NOISY_HALVING",
    "placement_for",
    "NOISY_PLACEMENT",
    "register",
    "get_agent",
    "make_agent",
    "names",
    "parse_spec",
]
