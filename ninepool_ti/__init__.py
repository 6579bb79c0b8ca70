"""ninepool_ti: the nine-ball world -- a batched event-based Taichi pool simulator and the game.

The public Python API::

    from ninepool_ti import simulate_shots, make_table, PhysicsParams   # physics
    from ninepool_ti import GameState, NineBall, macros, HeuristicEvaluator   # the game
    from ninepool_ti import make_agent   # players

Subpackages, each with its own curated ``__init__``: ``physics`` (a shot and all it needs),
``game`` (nine-ball on top of it), ``agents`` (players), ``io`` (files and pictures).
"""

__version__ = "0.1.0"

# isort: off
# First: physics.runtime sets Taichi's environment (no banner, no network) before any module
# imports taichi.
from ninepool_ti.physics import runtime  # noqa: E402, F401
# isort: on

from ninepool_ti.agents import Agent, Choice, get_agent, make_agent  # noqa: E402
from ninepool_ti.errors import ConfigError, InputError, NinepoolError  # noqa: E402
from ninepool_ti.game import (  # noqa: E402
    GameState,
    HeuristicEvaluator,
    Macro,
    NineBall,
    evaluate,
    macros,
    macros_batch,
    new_game,
    play_shot,
    random_break,
)
from ninepool_ti.physics import (  # noqa: E402
    BALL_IDS,
    POCKET_IDS,
    BallParams,
    CueParams,
    NoiseModel,
    PhysicsParams,
    ShotResults,
    Table,
    Trace,
    get_noise,
    make_table,
    simulate_shots,
)

__all__ = [
    "simulate_shots",
    "ShotResults",
    "Trace",
    "PhysicsParams",
    "BallParams",
    "CueParams",
    "NoiseModel",
    "get_noise",
    "Table",
    "make_table",
    "BALL_IDS",
    "POCKET_IDS",
    "GameState",
    "new_game",
    "play_shot",
    "random_break",
    "evaluate",
    "Macro",
    "macros",
    "macros_batch",
    "NineBall",
    "HeuristicEvaluator",
    "Agent",
    "Choice",
    "get_agent",
    "make_agent",
    "NinepoolError",
    "InputError",
    "ConfigError",
]
