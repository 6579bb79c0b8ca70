"""Players that think with the planner (``search.plan``) over the nine-ball game.

``PlannerAgent`` builds the game, the root, the plan and the choice; what tells players apart
is the evaluator. ``mcts`` is the paper's comparison player, "pure MCTS": the planner with the
heuristic evaluator (``game.heuristics``), no learned Q or pi. ``learn`` registers ``rl``, the
same planner with the trained nets.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ninepool_ti.agents.base import Agent, Choice, placement_spots
from ninepool_ti.agents.registry import register, shown
from ninepool_ti.errors import ConfigError
from ninepool_ti.game.heuristics import HeuristicEvaluator
from ninepool_ti.game.search_game import NineBall, micros_to_actions
from ninepool_ti.game.state import place_cue_ball
from ninepool_ti.game.value import ValueEvaluator, load_value
from ninepool_ti.physics.noise import is_noisy
from search import Decision, SearchConfig, plan_steps, run_steps
from search.batch import call

#: The robust re-ranking a planner uses under execution noise when its config sets none: the
#: 8 best root children over all macros (and each tried macro's best), 32 noisy replays each.
NOISY_ROBUST = dict(robust=32, robust_candidates=8, robust_across_macros=True)

#: Rounds of successive halving of those replays (``SearchConfig.robust_halving``) that mcts,
#: and rl with its budget, use under noise unless told: each round keeps the better half of
#: the candidates and doubles their replays. On fresh games under fastfiz noise it lifted mcts
#: from 19.2% to 21.7% (1,000 games, p = 0.043) and rl from 25.4% to 27.5% (2,000 games, p =
#: 0.017), for 1.6-2x the time a decision (docs/learning.md).
NOISY_HALVING = 3


def halving_for(agent: str, value, noise) -> int:
    """The rounds of halving of agent ``agent``'s option ``robust_halving``: as given (a whole
    number, 0 for none), or None: ``NOISY_HALVING`` under noise, 0 without."""
    if value is None:
        return NOISY_HALVING if is_noisy(noise) else 0
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(
            f"agent {agent!r} option 'robust_halving' must be an integer, not {shown(value)}"
        )
    return value


#: The trials' exploration scale (``explore``: the spread around pi(s, A) is ``MICRO_SIGMA``
#: times this) a planner uses under execution noise when none is given; 1 without noise. Under
#: fastfiz noise on 400 tuning games (seed 3001), mcts ran out 13.0% at 1, 17.5% at 1.5, 20.5%
#: at 2 and 18.5-20.5% at 3-4: a search that explores only the paper's spread finds too few
#: shots that survive the noise (docs/learning.md).
NOISY_EXPLORE = 2.0
#: The widest spread taken: 100x the paper's already spans every micro bound (30 degrees of aim,
#: 100 m/s of speed), and far beyond it the spread's square overflows.
EXPLORE_MAX = 100.0


def explore_for(explore, noise) -> float:
    """The exploration scale a planner uses: ``explore`` where given (checked), else
    ``NOISY_EXPLORE`` under noise and 1 without."""
    if explore is None:
        return NOISY_EXPLORE if is_noisy(noise) else 1.0
    if isinstance(explore, bool) or not (
        isinstance(explore, (int, float)) and 0 < explore <= EXPLORE_MAX
    ):
        raise ConfigError(
            f"agent option 'explore' must be a number in (0, {EXPLORE_MAX:g}], not {explore!r}"
        )
    return float(explore)


#: Ball in hand after the break, under noise: a planner searches from this many spots (the
#: best of ``placement_spots`` by its evaluator's value of the position) and places the cue
#: ball where its search values the shot it would play highest. 0: the straight-in rule of
#: ``Agent.place``. On 435 ball-in-hand games of 2,000 fresh ones under fastfiz noise, rl
#: ran out 53.6% of them against 36.3% with the straight-in rule (docs/learning.md).
NOISY_PLACEMENT = 4


def placement_for(agent: str, value, noise) -> int:
    """The spots a planner searches from with ball in hand (option ``placement``): as given
    (a whole number >= 0; 0 or 1: the straight-in rule), or None: ``NOISY_PLACEMENT`` under
    noise, 0 without."""
    if value is None:
        return NOISY_PLACEMENT if is_noisy(noise) else 0
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ConfigError(
            f"agent {agent!r} option 'placement' must be a whole number >= 0, not {shown(value)}"
        )
    return value


def for_noise(config: SearchConfig, noise) -> SearchConfig:
    """``config`` for shots that meet ``noise``: under noise, the robust re-ranking
    (``NOISY_ROBUST`` where the config has none), since the best noise-free outcome is
    optimistic; without noise, none (replays would repeat the same shot)."""
    if not is_noisy(noise):
        return dataclasses.replace(config, robust=0)
    if config.robust == 0:
        return dataclasses.replace(config, **NOISY_ROBUST)
    return config


class PlannerAgent(Agent):
    """The planner with ``evaluator_for(table)`` on ``NineBall(table, noise, ...)``.
    ``explore`` scales the trials' exploration around the policy's micro (``MICRO_SIGMA``);
    None: ``NOISY_EXPLORE`` under noise, 1 without (``explore_for``). ``value``: the value
    of the positions a trial leaves (``game.value.load_value``): ``"none"`` the evaluator's
    own max Q, ``"runout"`` the fitted run-out value that ships, or a model file."""

    def __init__(
        self,
        config: SearchConfig,
        noise=None,
        max_macros: int = 8,
        sweep: bool = False,
        noisy_trials: bool = False,
        explore: float | None = None,
        value: str = "none",
        placement: int = 0,
    ):
        self.explore = explore_for(explore, noise)
        self.placement = placement  # spots searched with ball in hand (placement_for)
        self.value = load_value(value)
        self._valued = None  # the ValueEvaluator over the last base evaluator
        self.config = config
        self.game_noise = noise if is_noisy(noise) else None
        self.max_macros = max_macros
        self.sweep = sweep
        self.noisy_trials = noisy_trials

    def evaluator_for(self, table):
        raise NotImplementedError

    def plan(self, state, table, rng) -> tuple[Decision, NineBall]:
        """(the planner's decision, the game it searched) for ``state``."""
        return run_steps(self.plan_steps(state, table, rng))

    def plan_steps(self, state, table, rng):
        """``plan`` as a generator of the search's calls (``search.plan_steps``)."""
        seed = int(rng.integers(2**31))
        game = NineBall(
            table,
            noise=self.game_noise,
            max_macros=self.max_macros,
            noisy_trials=self.noisy_trials,
            seed=seed,
            sweep=self.sweep,
            explore=self.explore,
        )
        root = game.root(state.balls, state.on_table)
        d = yield from plan_steps(game, self.search_evaluator(table), root, self.config, rng=seed)
        return d, game

    def search_evaluator(self, table):
        """``evaluator_for(table)``, valued by ``value`` where the agent has one (one wrapper
        per base evaluator, so that searches side by side merge their calls)."""
        base = self.evaluator_for(table)
        if self.value is None:
            return base
        if self._valued is None or self._valued.base is not base:
            self._valued = ValueEvaluator(base, self.value)
        return self._valued

    def place(self, state, table, rng):
        return run_steps(self.place_steps(state, table, rng))

    def place_steps(self, state, table, rng):
        """Ball in hand after the break: with ``placement`` K > 1, the K spots of
        ``placement_spots`` whose positions the evaluator values highest (its best Q over
        Omega(s): 2 V(s) - 1 with a run-out value, the best pot chance for mcts's heuristic),
        each searched as a decision would be; the cue ball goes where the search values its
        shot highest. Otherwise, and where fewer than two spots are free, ``Agent.place``."""
        spots = placement_spots(state, table) if self.placement > 1 else np.zeros((0, 2))
        if state.is_break or state.ball_on <= 0 or len(spots) < 2:
            return Agent.place(self, state, table, rng)
        balls = np.repeat(state.balls[None], len(spots), 0)
        balls[:, 0] = spots
        on = state.on_table.copy()
        on[0] = True
        game = NineBall(table, max_macros=self.max_macros)
        roots = [game.root(b, on) for b in balls]
        evaluator = self.search_evaluator(table)
        qs = yield from call(evaluator, "q", roots, [game.macros(r) for r in roots])
        worth = np.array([float(np.max(q)) if len(q) else -np.inf for q in qs])
        best, best_value = None, -np.inf
        for i in np.argsort(-worth, kind="stable")[: self.placement]:
            placed = place_cue_ball(state, spots[i], table)
            d, _ = yield from self.plan_steps(placed, table, rng)
            if d.value > best_value:
                best, best_value = spots[i], d.value
        return best

    def choose_macro(self, d: Decision, game: NineBall, rng):
        """The macro to play: the planner's A*."""
        return d.macro

    def info(self, d: Decision, game: NineBall) -> dict:
        return {"n_simulated": game.shots_simulated, "trials": d.num_trials, "value": d.value}

    def decide(self, state, table, rng):
        return run_steps(self.decide_steps(state, table, rng))

    def decide_steps(self, state, table, rng):
        d, game = yield from self.plan_steps(state, table, rng)
        macro = self.choose_macro(d, game, rng)
        micro = np.asarray(d.micro, dtype=np.float64)
        action = micros_to_actions(macro, micro[None])[0]
        return Choice(action, macro, self.info(d, game))


@register("mcts")
class MCTSAgent(PlannerAgent):
    plans_for_noise = True

    def __init__(
        self,
        noise=None,
        batch_size: int = 64,
        max_steps: int = 200,
        robust: int = 0,
        robust_candidates: int = 8,
        robust_halving: int | None = None,
        noisy_trials: bool = False,
        sigma_deg: float | None = None,
        max_macros: int = 8,
        sweep: bool = True,
        explore: float | None = None,
        value: str = "none",
        placement: int | None = None,
    ):
        if sigma_deg is not None and (
            isinstance(sigma_deg, bool)
            or not isinstance(sigma_deg, (int, float))
            or not 0 < sigma_deg < float("inf")
        ):
            raise ConfigError(
                f"agent 'mcts' option 'sigma_deg' must be a number above 0, not {sigma_deg!r}"
            )
        if isinstance(max_macros, bool) or not isinstance(max_macros, int) or max_macros < 1:
            raise ConfigError(
                f"agent 'mcts' option 'max_macros' must be a whole number >= 1, not {max_macros!r}"
            )
        noisy = is_noisy(noise)
        # Under execution noise the search ranks its best candidates by replays under noise.
        config = SearchConfig(
            batch_size=batch_size,
            max_steps=max_steps,
            robust=robust or (NOISY_ROBUST["robust"] if noisy else 0),
            robust_candidates=robust_candidates,
            robust_across_macros=noisy,
            robust_halving=halving_for("mcts", robust_halving, noise),
            # A sweep macro's policy is an exact shot found by simulation: try it as is.
            mean_first=sweep,
        )
        super().__init__(
            config,
            noise,
            max_macros,
            sweep,
            noisy_trials,
            explore,
            value,
            placement_for("mcts", placement, noise),
        )
        sigma = sigma_deg if sigma_deg is not None else (0.3 if noisy else 0.1)
        self.evaluator = HeuristicEvaluator(sigma)

    def evaluator_for(self, table):
        return self.evaluator
