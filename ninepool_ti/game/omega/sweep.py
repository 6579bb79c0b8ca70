"""Shots found by simulation where geometry finds none: the "sweep" macros.

Omega(s) (``omega.geometry``) knows direct shots, one-rail banks and kicks and two-ball
combinations.
When the cue ball is hidden from every way to pot (after a break, typically), it holds only
safety hits, and a run-out is lost whatever the micro. Yet a pot often exists: two- and
three-rail kicks, kiss shots. The batched simulator can look for them by brute force: one
kernel launch tries every cue direction on a fine grid at a few speeds, and the legal pots
become macros of kind "sweep" (aim ``phi``, stick speed ``speed``), ranked by how wide their
window of potting directions is (how often it finds one: docs/game.md).

Under exact physics such a shot pots for certain; under execution noise most are fragile,
which the search's robust replays (and the difficulty below) account for.
"""

from __future__ import annotations

import numpy as np

from ninepool_ti.game import rules
from ninepool_ti.game.omega.macro import Macro
from ninepool_ti.game.rules import ball_on
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.shots import simulate_shots
from ninepool_ti.physics.table import Table

SWEEP_PENALTY = 2.0  # difficulty = penalty / half-width of the potting window (rad)
SPEEDS = (1.5, 2.5, 3.5, 5.0)  # stick speeds tried (m/s)
STEP_DEG = 0.25  # cue-direction grid


def sweep_size(step_deg: float = STEP_DEG, speeds=SPEEDS) -> int:
    """Shots one sweep simulates."""
    return len(np.arange(0.0, 360.0, step_deg)) * len(speeds)


def with_sweeps(omega: list, balls, on_table, table: Table, params=DEFAULT):
    """(macros, shots simulated): ``omega`` itself when it has a way to pot, else the sweep
    macros found for the state followed by ``omega``'s safeties."""
    if not all(m.kind == "safe" for m in omega):
        return list(omega), 0
    found, simulated = _sweep(balls, on_table, table, params=params)
    return found + list(omega), simulated


def sweep_macros(balls, on_table, table: Table, **options) -> list:
    """Up to ``max_macros`` "sweep" macros for one state (balls [10, 2], on_table [10]): the
    legal pots among ``360 / step_deg x len(speeds)`` simulated centre-ball shots, the widest
    windows first, at least ``min_separation_deg`` apart. Empty when nothing pots. The
    options and their defaults are ``_sweep``'s."""
    return _sweep(balls, on_table, table, **options)[0]


def _sweep(
    balls,
    on_table,
    table: Table,
    step_deg: float = STEP_DEG,
    speeds=SPEEDS,
    max_macros: int = 4,
    min_separation_deg: float = 1.0,
    params=DEFAULT,
):
    """``sweep_macros`` and the number of shots it simulated (0 with no ball to shoot at)."""
    balls = np.asarray(balls, dtype=np.float64)
    on = np.asarray(on_table, dtype=bool)
    target = int(ball_on(on))
    if target < 1 or not on[0]:
        return [], 0
    phis = np.arange(0.0, 360.0, step_deg)
    nphi, nv = len(phis), len(speeds)
    acts = np.zeros((nv * nphi, 5))
    acts[:, 0] = np.repeat(np.asarray(speeds, dtype=np.float64), nphi)
    acts[:, 1] = np.tile(phis, nv)
    k = len(acts)
    res = simulate_shots(
        np.repeat(balls[None], k, 0),
        np.repeat(on[None], k, 0),
        acts,
        table=table,
        params=params,
        validate_input=False,
    )
    rewards, _ = rules.rewards_batch(res, np.repeat(on[None], k, 0))
    pots = rewards >= 0  # a legal pot (or the 9)
    grid = pots.reshape(nv, nphi)
    if not grid.any():
        return [], k
    # Runs of consecutive potting directions (circular) per speed: (width in steps, speed
    # index, the run's middle direction).
    cand = []
    for i in range(nv):
        row = grid[i]
        if row.all():
            cand.append((nphi, i, 0))
            continue
        start = int(np.argmin(row))  # a miss: runs never wrap past it
        run = []
        for j in ((np.arange(nphi) + start) % nphi).tolist() + [start]:
            if row[j]:
                run.append(j)
            elif run:
                cand.append((len(run), i, run[len(run) // 2]))
                run = []
    cand.sort(key=lambda c: -c[0])  # widest first (stable: slower speeds first on ties)
    out, taken = [], []
    C = balls[0]
    for w, i, j in cand:
        phi = float(phis[j])
        if any(abs((phi - p + 180.0) % 360.0 - 180.0) < min_separation_deg for p in taken):
            continue
        taken.append(phi)
        tol = np.radians(w * step_deg / 2.0)
        d = np.array([np.cos(np.radians(phi)), np.sin(np.radians(phi))])
        stub = C
        for length in (0.5, 0.25, 0.1):
            p = C + length * d
            if table.on_cloth(p[None], params.ball.R)[0]:
                stub = p
                break
        out.append(
            Macro(
                "sweep",
                -1,
                phi,
                0.0,
                0.0,
                0.0,
                SWEEP_PENALTY / tol,
                np.array([C, stub]),
                target,
                speed=float(speeds[i]),
            )
        )
        if len(out) >= max_macros:
            break
    return out, k
