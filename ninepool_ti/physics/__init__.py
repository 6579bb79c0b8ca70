"""A shot and everything it needs, knowing no rules: the batched shot API, the action space,
parameters, table geometry, execution noise, the Taichi runtime and the kernels.

Public API::

    from ninepool_ti.physics import simulate_shots, ShotResults, PhysicsParams, make_table
"""

# isort: off
# First: runtime sets Taichi's environment before any module imports taichi.
from ninepool_ti.physics import runtime

# isort: on
from ninepool_ti.physics import action
from ninepool_ti.physics.noise import FASTFIZ, NoiseModel, get_noise, is_noisy, noise_or_none
from ninepool_ti.physics.params import DEFAULT, BallParams, CueParams, PhysicsParams
from ninepool_ti.physics.shots import (
    ShotResults,
    Trace,
    simulate_shots,
    validate,
    validate_positions,
)
from ninepool_ti.physics.table import BALL_IDS, POCKET_IDS, Table, make_table
from ninepool_ti.physics.trajectory import paths, position_at

__all__ = [
    "simulate_shots",
    "validate",
    "validate_positions",
    "ShotResults",
    "Trace",
    "PhysicsParams",
    "BallParams",
    "CueParams",
    "DEFAULT",
    "Table",
    "make_table",
    "BALL_IDS",
    "POCKET_IDS",
    "NoiseModel",
    "FASTFIZ",
    "get_noise",
    "is_noisy",
    "noise_or_none",
    "paths",
    "position_at",
    "action",
    "runtime",
]
