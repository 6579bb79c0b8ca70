"""A putting game on a cushioned table: a second game written only against the protocols.

A stone on a ``TABLE_WIDTH x TABLE_HEIGHT`` table is struck once and slides in a straight
line under constant (Coulomb) friction deceleration ``DECELERATION``, bouncing off the four
cushions (mirror reflection, keeping ``RESTITUTION`` of its speed) until it stops. Round
guards (obstacles) absorb a stone that touches them. The shot scores when the stone stops
within ``TARGET_RADIUS`` of the target.

* Macros (``Route``): aim straight at the target, or bank off one or two cushions (aim at
  the target's image in the unfolded table).
* Micros: ``(angle offset from the route's aim [rad], speed [m/s])``.
* Reward: a stone stopping in the target scores ``1 - 0.5 (d / R)^2`` less ``CUSHION_COST``
  per cushion touched (bank shots score less); a miss scores ``-min(1, (d - R) / MISS_SCALE)``
  and a stone lost on a guard ``-1``. Every shot is terminal.
* Execution noise (``simulate_noisy``): Gaussian on the angle (``ANGLE_NOISE`` rad) and
  relative Gaussian on the speed (``SPEED_NOISE``).

The evaluator is a crude heuristic: ``Q`` from the unfolded path length only, and ``pi`` the
physics default shot on an empty table. Both ignore the guards, so the evaluator's own
choice is often blocked, and only the search's trials find that out. The best play under
noise is found by brute force (``optimum``): a grid over the micros of every route, refined
locally and scored with many noise draws.
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import List, Optional, Sequence, Tuple

import numpy as np

from search import MicroSpace, SearchConfig, plan

TABLE_WIDTH = 2.0  # m, x extent
TABLE_HEIGHT = 1.0  # m, y extent
DECELERATION = 0.5  # m/s^2, mu * g of the sliding friction
RESTITUTION = 0.8  # fraction of the speed kept at a cushion
STONE_RADIUS = 0.02  # m
TARGET_RADIUS = 0.06  # m, a shot scores when the stone's centre stops this close
CUSHION_COST = 0.1  # reward lost per cushion touched by a scoring shot
MISS_SCALE = 1.0  # m, a miss this far outside the target scores -1
LOST_REWARD = -1.0  # reward of a stone absorbed by a guard
MAX_BOUNCES = 8  # cushion contacts simulated; a stone still moving then is stopped there
ANGLE_NOISE = 0.01  # rad, SD of the execution error on the direction
SPEED_NOISE = 0.02  # SD of the relative execution error on the speed
GUARD_RADIUS = 0.08  # m, radius of a guard
MIN_START_DISTANCE = 0.6  # m, starts put the stone at least this far from the target
_LOCAL_CELLS = 11  # cells per dimension of the optimum's local grid

MICRO_SPACE = MicroSpace(
    low=np.array([-0.15, 0.2]),  # angle offset [rad], speed [m/s]
    high=np.array([0.15, 3.0]),
    # Exploration noise of the search, per dimension: below the execution noise, because
    # pi is already the right shot on an empty table and the scoring patch is small.
    sigma=np.array([0.004, 0.02]),
)

# Centre positions where a stone touches a cushion.
_X_MIN, _X_MAX = STONE_RADIUS, TABLE_WIDTH - STONE_RADIUS
_Y_MIN, _Y_MAX = STONE_RADIUS, TABLE_HEIGHT - STONE_RADIUS


@dataclasses.dataclass(frozen=True)
class PuttState:
    """A position: where the stone is, where the target is, and the guards."""

    stone: Tuple[float, float]  # (x, y) m
    target: Tuple[float, float]  # (x, y) m
    guards: Tuple[Tuple[float, float], ...]  # centres (x, y) m, radius GUARD_RADIUS each


_CUSHION_NAMES = ("left", "right", "bottom", "top")


def _reflect(point: np.ndarray, cushion: str) -> np.ndarray:
    """Mirror image of ``point [2]`` across the line a stone's centre touches ``cushion`` at."""
    x, y = point
    return {
        "left": np.array([2 * _X_MIN - x, y]),
        "right": np.array([2 * _X_MAX - x, y]),
        "bottom": np.array([x, 2 * _Y_MIN - y]),
        "top": np.array([x, 2 * _Y_MAX - y]),
    }[cushion]


@dataclasses.dataclass(frozen=True)
class Route:
    """A macro: the cushions a shot means to use, in order (``()`` for straight in).

    The route aims at the target's image in the unfolded table: reflecting the target
    across the last cushion, then the one before, and so on. A straight line to any image
    of the target folds back onto a path that ends at the target.
    """

    cushions: Tuple[str, ...] = ()

    @property
    def name(self) -> str:
        return "direct" if not self.cushions else "bank-" + "-".join(self.cushions)


def _routes() -> Tuple[Route, ...]:
    """Straight in, the four one-cushion banks and the eight distinct two-cushion banks.

    Reflections across two perpendicular cushions commute (same image), so of each such
    pair only the order starting with a side cushion (left/right) is kept; parallel pairs
    (e.g. left then right) give two distinct images.
    """
    routes = [Route()] + [Route((c,)) for c in _CUSHION_NAMES]
    for first, second in itertools.permutations(_CUSHION_NAMES, 2):
        parallel = {first, second} in ({"left", "right"}, {"bottom", "top"})
        if parallel or first in ("left", "right"):
            routes.append(Route((first, second)))
    return tuple(routes)


ROUTES = _routes()


def aim_point(state: PuttState, route: Route) -> np.ndarray:
    """The target's image the route aims at (the target itself for ``direct``)."""
    point = np.array(state.target, dtype=np.float64)
    for cushion in reversed(route.cushions):
        point = _reflect(point, cushion)
    return point


def route_geometry(state: PuttState, route: Route) -> Tuple[float, float]:
    """``(aim angle [rad], unfolded path length [m])`` of a route."""
    delta = aim_point(state, route) - np.array(state.stone)
    return float(np.arctan2(delta[1], delta[0])), float(np.hypot(delta[0], delta[1]))


def contact_distances(state: PuttState, route: Route) -> np.ndarray:
    """Distances along the unfolded line at which the stone meets a cushion: ``[n]`` sorted.

    In the unfolded plane the cushions are the lines ``x = _X_MIN + i * span_x`` and
    ``y = _Y_MIN + j * span_y``; every crossing of the straight line from the stone to the
    target's image is one contact.
    """
    start = np.array(state.stone, dtype=np.float64)
    end = aim_point(state, route)
    length = float(np.hypot(*(end - start)))
    hits = []
    for axis, (lo, hi) in enumerate(((_X_MIN, _X_MAX), (_Y_MIN, _Y_MAX))):
        span = hi - lo
        a, b = sorted((start[axis], end[axis]))
        first, last = np.ceil((a - lo) / span), np.floor((b - lo) / span)
        for i in np.arange(first, last + 1):
            line = lo + i * span
            if a < line < b:
                hits.append(abs(line - start[axis]) / abs(end[axis] - start[axis]) * length)
    return np.sort(np.array(hits, dtype=np.float64))


def stopping_speed(length: float, contacts: np.ndarray) -> float:
    """Initial speed that stops the stone after ``length`` m of path with cushion contacts
    at the distances ``contacts`` (each keeping ``RESTITUTION`` of the speed), no guards.

    Backwards from the stop: ``v^2`` grows by ``2 a`` per metre travelled and is divided
    by ``RESTITUTION^2`` across each contact.
    """
    v_squared, position = 0.0, length
    for contact in contacts[::-1]:
        v_squared = (v_squared + 2.0 * DECELERATION * (position - contact)) / RESTITUTION**2
        position = contact
    return float(np.sqrt(v_squared + 2.0 * DECELERATION * position))


def roll(state: PuttState, angles: np.ndarray, speeds: np.ndarray):
    """Vectorised physics of ``K`` shots from ``state``.

    Args:
        angles: float ``[K]`` absolute directions (rad).
        speeds: float ``[K]`` initial speeds (m/s).

    Returns:
        ``(final [K, 2], lost [K] bool, cushions [K] int)``: where each stone stops, whether
        a guard absorbed it, and how many cushions it touched.
    """
    k = angles.shape[0]
    final = np.tile(np.array(state.stone, dtype=np.float64), (k, 1))
    lost = np.zeros(k, dtype=bool)
    cushions = np.zeros(k, dtype=np.int64)
    guards = np.array(state.guards, dtype=np.float64).reshape(-1, 2)
    reach = GUARD_RADIUS + STONE_RADIUS
    # Work on the moving stones only: ``rows`` maps them back to their shot.
    rows = np.arange(k)
    pos = final.copy()
    direction = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    speed = np.maximum(np.asarray(speeds, dtype=np.float64), 0.0)
    for bounce in range(MAX_BOUNCES + 1):
        if rows.size == 0:
            break
        stop_dist = speed**2 / (2.0 * DECELERATION)
        ux, uy = direction[:, 0], direction[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            tx = np.where(ux > 0, (_X_MAX - pos[:, 0]) / ux, (_X_MIN - pos[:, 0]) / ux)
            ty = np.where(uy > 0, (_Y_MAX - pos[:, 1]) / uy, (_Y_MIN - pos[:, 1]) / uy)
        # A zero component never reaches that pair of cushions.
        tx = np.where(ux == 0, np.inf, np.maximum(tx, 0.0))
        ty = np.where(uy == 0, np.inf, np.maximum(ty, 0.0))
        t_wall = np.minimum(tx, ty)
        t_guard = np.full(rows.size, np.inf)
        for centre in guards:
            # The ray pos + t * dir meets the circle |x - centre| = reach at
            # t = -b - sqrt(b^2 - c), b = dir . (pos - centre), c = |pos - centre|^2 - reach^2.
            rel = pos - centre
            b = np.einsum("ij,ij->i", direction, rel)
            c = np.einsum("ij,ij->i", rel, rel) - reach**2
            disc = b * b - c
            t = -b - np.sqrt(np.maximum(disc, 0.0))
            hit = (disc >= 0) & (t >= 0) & (c > 0)
            t_guard = np.where(hit, np.minimum(t_guard, t), t_guard)
        travel = np.minimum(np.minimum(stop_dist, t_wall), t_guard)
        pos = pos + direction * travel[:, None]
        hits_guard = t_guard <= np.minimum(stop_dist, t_wall)
        bounces = ~hits_guard & (stop_dist > t_wall)
        if bounce == MAX_BOUNCES:
            bounces[:] = False  # out of simulated contacts: the stone stays where it is
        lost[rows[hits_guard]] = True
        final[rows] = pos
        # Reflect the direction at the cushion(s) met (both at a corner), lose speed.
        direction[bounces & (tx <= ty), 0] *= -1.0
        direction[bounces & (ty <= tx), 1] *= -1.0
        cushions[rows[bounces]] += 1
        speed = RESTITUTION * np.sqrt(np.maximum(speed**2 - 2.0 * DECELERATION * t_wall, 0.0))
        rows, pos, direction, speed = (
            rows[bounces],
            pos[bounces],
            direction[bounces],
            speed[bounces],
        )
    return final, lost, cushions


def score(state: PuttState, final: np.ndarray, lost: np.ndarray, cushions: np.ndarray):
    """``(rewards [K], success [K] bool)`` of stones stopped at ``final [K, 2]``."""
    dist = np.hypot(final[:, 0] - state.target[0], final[:, 1] - state.target[1])
    success = ~lost & (dist <= TARGET_RADIUS)
    in_target = 1.0 - 0.5 * (dist / TARGET_RADIUS) ** 2 - CUSHION_COST * cushions
    miss = -np.minimum(1.0, (dist - TARGET_RADIUS) / MISS_SCALE)
    reward = np.where(lost, LOST_REWARD, np.where(success, in_target, miss))
    return reward, success


def noisy_micros(micros: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Apply the execution noise to micros ``[K, 2]`` (independent per row)."""
    k = micros.shape[0]
    noisy = micros.astype(np.float64, copy=True)
    noisy[:, 0] += ANGLE_NOISE * rng.standard_normal(k)
    noisy[:, 1] *= 1.0 + SPEED_NOISE * rng.standard_normal(k)
    return noisy


class PuttingGame:
    """``NoisyMacroGame`` for the putting game. ``simulate`` is the noise-free model."""

    micro_space = MICRO_SPACE

    def macros(self, state: PuttState) -> Sequence[Route]:
        return ROUTES

    def outcome(self, state: PuttState, route: Route, micros: np.ndarray):
        """``(final [K, 2], rewards [K], success [K])`` of micros ``[K, 2]`` as played."""
        aim, _ = route_geometry(state, route)
        final, lost, cushions = roll(state, aim + micros[:, 0], micros[:, 1])
        reward, success = score(state, final, lost, cushions)
        return final, reward, success

    def _as_result(self, state: PuttState, final: np.ndarray, reward: np.ndarray):
        next_states = [dataclasses.replace(state, stone=(float(x), float(y))) for x, y in final]
        return next_states, reward, np.ones(len(reward), dtype=bool)

    def simulate(self, state: PuttState, route: Route, micros: np.ndarray):
        final, reward, _ = self.outcome(state, route, micros)
        return self._as_result(state, final, reward)

    def simulate_noisy(self, state: PuttState, route: Route, micros: np.ndarray, seed: int):
        noisy = noisy_micros(micros, np.random.default_rng(seed))
        final, reward, _ = self.outcome(state, route, noisy)
        return self._as_result(state, final, reward)


class HeuristicEvaluator:
    """A crude ``Evaluator``: no learning and no knowledge of the guards.

    ``Q(s, A) = 0.9 - 0.2 * unfolded length - CUSHION_COST * cushions`` (short, simple
    routes look better); ``pi(s, A)`` is the physics default: straight at the route's aim
    point with the speed that stops at the target on an empty table. Guards can block that
    shot, which only trials reveal.
    """

    def q(
        self, states: Sequence[PuttState], macros_per_state: Sequence[Sequence[Route]]
    ) -> List[np.ndarray]:
        out = []
        for state, routes in zip(states, macros_per_state):
            values = []
            for route in routes:
                _, length = route_geometry(state, route)
                values.append(0.9 - 0.2 * length - CUSHION_COST * len(route.cushions))
            out.append(np.array(values))
        return out

    def policy(self, state: PuttState, macros: Sequence[Route]) -> np.ndarray:
        means = []
        for route in macros:
            _, length = route_geometry(state, route)
            means.append((0.0, stopping_speed(length, contact_distances(state, route))))
        return np.array(means)


def random_start(rng: np.random.Generator, guard_on_line: bool) -> PuttState:
    """A random position; with ``guard_on_line`` one guard sits on the direct line."""
    margin = 0.1
    while True:
        stone = rng.uniform([margin, margin], [TABLE_WIDTH - margin, TABLE_HEIGHT - margin])
        target = rng.uniform([margin, margin], [TABLE_WIDTH - margin, TABLE_HEIGHT - margin])
        if np.hypot(*(target - stone)) >= MIN_START_DISTANCE:
            break
    guards = []
    while len(guards) < 2:
        if guard_on_line and not guards:
            g = stone + rng.uniform(0.35, 0.65) * (target - stone)
        else:
            g = rng.uniform([margin, margin], [TABLE_WIDTH - margin, TABLE_HEIGHT - margin])
        clear = GUARD_RADIUS + STONE_RADIUS + 0.05
        if np.hypot(*(g - stone)) > clear and np.hypot(*(g - target)) > clear + TARGET_RADIUS:
            guards.append((float(g[0]), float(g[1])))
    return PuttState(
        stone=(float(stone[0]), float(stone[1])),
        target=(float(target[0]), float(target[1])),
        guards=tuple(guards),
    )


def success_rate(
    game: PuttingGame, state: PuttState, route: Route, micro: np.ndarray, draws: int, seed: int
) -> float:
    """Probability that ``micro`` on ``route`` scores under execution noise (Monte Carlo)."""
    rows = np.repeat(np.asarray(micro, dtype=np.float64)[None, :], draws, axis=0)
    noisy = noisy_micros(rows, np.random.default_rng(seed))
    _, _, success = game.outcome(state, route, noisy)
    return float(success.mean())


def optimum(
    game: PuttingGame, state: PuttState, draws: int = 128, seed: int = 0
) -> Tuple[Route, np.ndarray]:
    """Brute-force best play under noise: ``(route, micro [2])`` of highest success rate.

    For every route: a noise-free grid over the whole micro box locates the scoring shot
    that stops closest to the target's centre (routes without one are skipped), then a
    local grid around it (+-3 execution SDs per dimension) is scored with ``draws`` common
    noise draws, and the best cell over all routes is kept. (The scoring region of a route
    is one small patch of its micro box, which the local grid covers.)
    """
    low, high = MICRO_SPACE.low, MICRO_SPACE.high
    coarse = np.stack(
        np.meshgrid(np.linspace(low[0], high[0], 61), np.linspace(low[1], high[1], 121)), -1
    ).reshape(-1, 2)
    rng = np.random.default_rng(seed)
    angle_noise = ANGLE_NOISE * rng.standard_normal(draws)
    speed_noise = SPEED_NOISE * rng.standard_normal(draws)
    best = (-1.0, ROUTES[0], np.array([0.0, float(low[1])]))
    for route in ROUTES:
        _, reward, success = game.outcome(state, route, coarse)
        if not success.any():
            # No noise-free shot of this route scores (blocked or out of reach), so its
            # chance under noise is negligible next to a route that does.
            continue
        # Rewards grow towards the target centre: the best cell is the patch's middle.
        centre = coarse[int(np.argmax(reward))]
        span = 3.0 * np.array([ANGLE_NOISE, SPEED_NOISE * centre[1]])
        cells = np.stack(
            np.meshgrid(
                np.linspace(centre[0] - span[0], centre[0] + span[0], _LOCAL_CELLS),
                np.linspace(centre[1] - span[1], centre[1] + span[1], _LOCAL_CELLS),
            ),
            -1,
        ).reshape(-1, 2)
        cells = MICRO_SPACE.clip(cells)
        rows = np.repeat(cells, draws, axis=0)
        rows[:, 0] += np.tile(angle_noise, len(cells))
        rows[:, 1] *= 1.0 + np.tile(speed_noise, len(cells))
        _, _, ok = game.outcome(state, route, rows)
        rates = ok.reshape(len(cells), draws).mean(axis=1)
        i = int(np.argmax(rates))
        if rates[i] > best[0]:
            best = (float(rates[i]), route, cells[i])
    return best[1], best[2]


def evaluate(
    episodes: int = 24,
    seed: int = 0,
    config: Optional[SearchConfig] = None,
    draws: int = 1000,
    optimum_draws: int = 128,
) -> dict:
    """Success rates of the planner, the no-search baseline and the brute-force optimum.

    Each episode is a random start (every other one with a guard on the direct line). Every
    play is scored by its success probability under execution noise, estimated with
    ``draws`` noise draws shared by the three players (common random numbers); the rates are
    the means over the episodes. The baseline plays the evaluator's own choice without
    search: the macro of highest prior ``Q`` and its mean micro ``pi``. The planner's
    default ``config`` is the paper's with ``batch_size=16``, ``robust=64`` and
    ``robust_candidates=8``.

    Returns:
        ``{"game", "trials", "planner_success", "baseline_success", "optimum_success",
        "random_success", "episodes"}``; ``trials`` is the mean number of renewal trials per
        decision and ``random_success`` the rate of uniformly random micros and routes.
    """
    config = (
        SearchConfig(batch_size=16, robust=64, robust_candidates=8) if config is None else config
    )
    game, evaluator = PuttingGame(), HeuristicEvaluator()
    rng = np.random.default_rng(seed)
    planner, baseline, best, random, trials = [], [], [], [], []
    for episode in range(episodes):
        state = random_start(rng, guard_on_line=episode % 2 == 0)
        eval_seed = int(rng.integers(2**31))
        decision = plan(game, evaluator, state, config, rng=int(rng.integers(2**31)))
        trials.append(decision.num_trials)
        planner.append(success_rate(game, state, decision.macro, decision.micro, draws, eval_seed))
        prior = evaluator.q([state], [ROUTES])[0]
        route = ROUTES[int(np.argmax(prior))]
        default = MICRO_SPACE.clip(evaluator.policy(state, [route])[0])
        baseline.append(success_rate(game, state, route, default, draws, eval_seed))
        opt_route, opt_micro = optimum(game, state, draws=optimum_draws, seed=eval_seed + 1)
        best.append(success_rate(game, state, opt_route, opt_micro, draws, eval_seed))
        random_micros = rng.uniform(MICRO_SPACE.low, MICRO_SPACE.high, size=(draws, 2))
        random_routes = rng.integers(len(ROUTES), size=draws)
        hits = [
            game.outcome(state, ROUTES[r], random_micros[random_routes == r])[2]
            for r in range(len(ROUTES))
        ]
        random.append(float(np.concatenate(hits).mean()))
    return {
        "game": "putting",
        "trials": float(np.mean(trials)),
        "planner_success": float(np.mean(planner)),
        "baseline_success": float(np.mean(baseline)),
        "optimum_success": float(np.mean(best)),
        "random_success": float(np.mean(random)),
        "episodes": episodes,
    }
