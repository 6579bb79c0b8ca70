"""Macro actions Omega(s): macro records, the numpy geometry (the reference), its Taichi twin
and the simulated sweeps."""

from ninepool_ti.game.omega.geometry import macros, macros_batch, pocket_targets, safe_macros
from ninepool_ti.game.omega.macro import (
    KINDS,
    MAX_POINTS,
    Macro,
    MacroSet,
    difficulties,
    natural_speed,
    phis,
)
from ninepool_ti.game.omega.sweep import sweep_macros, with_sweeps

__all__ = [
    "macros",
    "macros_batch",
    "safe_macros",
    "pocket_targets",
    "Macro",
    "MacroSet",
    "KINDS",
    "MAX_POINTS",
    "difficulties",
    "phis",
    "natural_speed",
    "with_sweeps",
    "sweep_macros",
]
