"""Nine-ball on top of the physics: WPA rules, the game state, racks, Omega(s), the paper's
feature planes, the run-out protocol, the game as the search library sees it and the learned
run-out value of a position."""

from ninepool_ti.game import features, omega, rules, value
from ninepool_ti.game.heuristics import HeuristicEvaluator, default_micros, heuristic_q
from ninepool_ti.game.omega import Macro, MacroSet, macros, macros_batch
from ninepool_ti.game.racks import rack_nine, random_actions, random_layouts
from ninepool_ti.game.rules import ShotContext, Verdict, ball_on, judge
from ninepool_ti.game.runout import GameResult, evaluate, play_run, play_runs, random_break, wilson
from ninepool_ti.game.search_game import (
    MICRO_HIGH,
    MICRO_LOW,
    NineBall,
    NineState,
    micros_to_actions,
)
from ninepool_ti.game.state import (
    GameState,
    ShotRecord,
    apply_verdict,
    new_game,
    place_cue_ball,
    play_shot,
)

__all__ = [
    "rules",
    "omega",
    "GameState",
    "ShotRecord",
    "new_game",
    "place_cue_ball",
    "play_shot",
    "apply_verdict",
    "ShotContext",
    "Verdict",
    "judge",
    "ball_on",
    "rack_nine",
    "random_layouts",
    "random_actions",
    "Macro",
    "MacroSet",
    "macros",
    "macros_batch",
    "features",  # the module: features.features(...), features.N_PLANES
    "value",  # the module: the run-out value V(s) (value.RunOutValue, value.ValueEvaluator)
    "NineBall",
    "NineState",
    "micros_to_actions",
    "MICRO_LOW",
    "MICRO_HIGH",
    "HeuristicEvaluator",
    "heuristic_q",
    "default_micros",
    "evaluate",
    "play_run",
    "play_runs",
    "random_break",
    "wilson",
    "GameResult",
]
