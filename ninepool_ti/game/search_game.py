"""Nine-ball as a ``search.MacroGame``: macros are Omega(s), micros (dpsi, V0, theta, a, b).

One ``simulate`` (or ``simulate_batch``: rows of several macros) call is one
``simulate_shots`` kernel launch for its K micros, one vectorised referee
(``rules.rewards_batch``), then one batched ``macros_batch`` for the K next states (cached on
them, so the planner's later ``macros(s')`` calls cost nothing). Rewards are the paper's: 1
for a legal 9, 0 for another legal pot, -1 for a miss or a foul; a run ends (terminal) on
anything but a legal pot.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ninepool_ti.errors import InputError
from ninepool_ti.game import rules
from ninepool_ti.game.omega.geometry import macros_batch
from ninepool_ti.game.omega.macro import MacroSet
from ninepool_ti.game.omega.sweep import with_sweeps
from ninepool_ti.physics.action import SEARCH_MISCUE_MARGIN, inside_miscue
from ninepool_ti.physics.noise import noise_or_none
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.shots import simulate_shots, validate_positions
from ninepool_ti.physics.table import Table, make_table
from search import MicroSpace

# Micro (dpsi deg, V0 m/s, theta deg, a, b): bounds and the search's exploration scales.
MICRO_LOW = np.array([-3.0, 0.3, 0.0, -0.5, -0.5])
MICRO_HIGH = np.array([3.0, 7.0, 20.0, 0.5, 0.5])
MICRO_SIGMA = np.array([0.3, 1.0, 1.0, 0.2, 0.3])
MICRO_NAMES = ("dpsi", "V0", "theta", "a", "b")


@dataclass(eq=False)
class NineState:
    """A search state: the balls before a shot (the shooter's run goes on)."""

    balls: np.ndarray  # [10, 2]
    on_table: np.ndarray  # [10] bool
    omega: list | MacroSet | None = field(default=None, repr=False)  # cached Omega(s)


def micros_to_actions(macro, micros: np.ndarray, params=DEFAULT) -> np.ndarray:
    """[K, 5] actions (V0, phi, theta, a, b) for a macro and micros [K, 5]; tip offsets are
    pulled inside the miscue disc. ``macro`` may also be a sequence of K macros, one per row."""
    m = np.asarray(micros, dtype=np.float64)
    if isinstance(macro, (list, tuple)):
        phi = np.array([a.phi for a in macro], dtype=np.float64)
    else:
        phi = macro.phi
    act = np.empty_like(m)
    act[:, 0] = m[:, 1]
    act[:, 1] = (phi + m[:, 0]) % 360.0
    act[:, 2] = m[:, 2]
    act[:, 3:5] = inside_miscue(m[:, 3:5].copy(), params.miscue_radius, SEARCH_MISCUE_MARGIN)
    return act


class NineBall:
    """The run-out game seen by the planner."""

    def __init__(
        self,
        table: Table | None = None,
        noise=None,
        params=DEFAULT,
        max_macros: int = 8,
        noisy_trials: bool = False,
        seed: int = 0,
        sweep: bool = False,
        explore: float = 1.0,
    ):
        self.table = table or make_table("9ft")
        self.noise = noise_or_none(noise)
        self.params = params
        self.max_macros = max_macros
        # Imagine the search's own trials under the execution noise too (off: the paper).
        self.noisy_trials = noisy_trials and self.noise is not None
        self.seed = int(seed)
        # At the root only: when Omega(s) holds nothing but safeties, add the pots a sweep of
        # simulated cue directions finds (``omega.sweep``).
        self.sweep = sweep
        # The trials' exploration around pi(s, A): MICRO_SIGMA times ``explore``.
        self.micro_space = MicroSpace(MICRO_LOW, MICRO_HIGH, MICRO_SIGMA * float(explore))
        self.shots_simulated = 0
        self._calls = 0

    def root(self, balls, on_table) -> NineState:
        """The state the search starts from; a position no shot can start from (a ball at
        NaN or off the cloth, two overlapping, no cue ball) is an InputError."""
        state = NineState(np.asarray(balls, float), np.asarray(on_table, bool))
        if state.balls.shape != (10, 2) or state.on_table.shape != (10,):
            raise InputError(
                f"a root is balls [10, 2] and on_table [10], got {state.balls.shape} and "
                f"{state.on_table.shape}",
                field="balls",
            )
        p, b, on = self.params, state.balls[None], state.on_table[None]
        validate_positions(b, on, self.table, p.ball.R, p.cushion_clearance, [None])
        if self.sweep:
            omega = self.macros(state)
            both, n = with_sweeps(omega, state.balls, state.on_table, self.table, self.params)
            if n:
                self.shots_simulated += n
                state.omega = both[: max(self.max_macros, len(both) - len(omega) + 1)]
        return state

    def macros(self, state: NineState):
        if state.omega is None:
            state.omega = macros_batch(
                state.balls[None], state.on_table[None], self.table, max_per_state=self.max_macros
            )[0]
        return state.omega

    def _outcomes(self, state, macro, micros, noise_seed=None):
        """Outcomes of K micros; ``macro`` is one macro or a list of K (one per row)."""
        return _outcomes_many([(self, state, macro, micros, noise_seed)])[0]

    @property
    def merge_key(self):
        """Games whose simulations ``search.run_batch`` may make in one launch
        (``simulate_merged``): the same table, physics parameters and Omega(s) size."""
        return (id(self.table), id(self.params), self.max_macros)

    def _seed_of(self, method: str, args: tuple):
        """The noise seed a call of ``method`` uses (advancing the trials' counter as the
        call itself would)."""
        if method in ("simulate_noisy", "simulate_noisy_batch"):
            return int(args[3])
        if self.noisy_trials:
            self._calls += 1
            return self.seed * 7919 + self._calls
        return None

    def simulate_merged(self, calls):
        """The results of ``calls`` [(game, method, args)], the games' simulations of one
        round of ``search.run_batch``, in ONE ``simulate_shots`` launch, one referee and one
        Omega(s) batch: each what ``getattr(game, method)(*args)`` returns."""
        items = []
        for game, method, args in calls:
            state, macro, micros = args[:3]
            if method.endswith("_batch"):
                macro = list(macro)
            items.append((game, state, macro, micros, game._seed_of(method, args)))
        return _outcomes_many(items)

    def simulate(self, state, macro, micros):
        return self._outcomes(state, macro, micros, self._seed_of("simulate", ()))

    def simulate_batch(self, state, macros, micros):
        """Rows with different macros in one kernel launch (``search.BatchMacroGame``)."""
        return self.simulate(state, list(macros), micros)

    def simulate_noisy(self, state, macro, micros, seed):
        return self._outcomes(state, macro, micros, noise_seed=int(seed))

    def simulate_noisy_batch(self, state, macros, micros, seed):
        return self.simulate_noisy(state, list(macros), micros, seed)


def _outcomes_many(items):
    """[(next states, rewards, terminal)] of items [(game, state, macro, micros, noise_seed)]
    (``macro`` one macro or one per row; ``noise_seed`` None for exact shots): all rows in one
    ``simulate_shots`` launch, one ``rules.rewards_batch`` and one ``macros_batch`` of the
    live next states. Every row's outcome is what it is alone (the kernels work row by row).
    The games share a table, physics parameters and Omega(s) size (``merge_key``)."""
    first = items[0][0]
    acts, balls, on, sizes = [], [], [], []
    for game, state, macro, micros, noise_seed in items:
        a = micros_to_actions(macro, micros, game.params)
        k = len(a)
        if noise_seed is not None and game.noise is not None:
            a = game.noise.apply(a, seed=noise_seed, shot_index=np.arange(k))
        acts.append(a)
        balls.append(np.repeat(state.balls[None], k, 0))
        on.append(np.repeat(state.on_table[None], k, 0))
        sizes.append(k)
        game.shots_simulated += k
    acts, oo = np.concatenate(acts), np.concatenate(on)
    res = simulate_shots(
        np.concatenate(balls),
        oo,
        acts,
        table=first.table,
        params=first.params,
        validate_input=False,
    )
    rewards, continues = rules.rewards_batch(res, oo)
    terminal = ~continues
    nxt = [NineState(res.final_xy[i], res.on_table[i]) for i in range(len(acts))]
    live = np.nonzero(continues)[0]
    if len(live):
        # Lazy: the search reads most of these only through their difficulties.
        om = macros_batch(
            res.final_xy[live],
            res.on_table[live],
            first.table,
            max_per_state=first.max_macros,
            lazy=True,
        )
        for i, o in zip(live, om):
            nxt[i].omega = o
    out, start = [], 0
    for k in sizes:
        stop = start + k
        out.append((nxt[start:stop], rewards[start:stop], terminal[start:stop]))
        start = stop
    return out
