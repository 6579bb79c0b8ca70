"""Physical parameters with cited defaults (SI units).

Defaults follow the literature and match pooltool 0.6.0's defaults, so that our results can be
compared with ``tests/data/pooltool_reference_shots.json`` (its ``physics`` block).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ninepool_ti.errors import ConfigError, brief, is_whole
from ninepool_ti.physics.kernels import layout as L

BALL_BALL_MODELS = ("frictional_inelastic", "frictionless_elastic")
CUSHION_MODELS = ("stronge_compliant", "han2005")
# Where a ball meets a cushion nose and the contact normal there (docs/physics.md, "Cushion
# contact geometry"): pooltool 0.6.0's, or the true contact of the sphere with the nose edge.
CUSHION_GEOMETRIES = ("pooltool", "exact")
MAX_EVENTS_LIMIT = 2**31 - 1  # the kernel counts events in 32-bit integers


_NOT_NUMBERS = ("ball_ball", "cushion", "cushion_geometry", "max_events")  # checked by name


def _check_numbers(p: "PhysicsParams") -> None:
    """Every number a finite float (no NaN or inf reaches the kernel): a ConfigError naming
    the field."""
    if not isinstance(p.ball, BallParams) or not isinstance(p.cue, CueParams):
        raise ConfigError("ball and cue must be a BallParams and a CueParams")
    for where, obj in (("", p), ("ball.", p.ball), ("cue.", p.cue)):
        for name, value in vars(obj).items():
            if isinstance(value, (BallParams, CueParams)) or name in _NOT_NUMBERS:
                continue
            if name == "squirt":
                if not isinstance(value, (bool, np.bool_)):
                    raise ConfigError(f"cue.squirt must be true or false, not {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                raise ConfigError(f"{where}{name} must be a number, not {value!r}")
            try:
                finite = np.isfinite(float(value))
            except OverflowError:  # an int past any float
                finite = False
            if not finite:
                raise ConfigError(f"{where}{name} must be finite, not {brief(value)}")


@dataclass(frozen=True)
class BallParams:
    """Ball and cloth properties."""

    m: float = 0.170097  # kg; WPA ball 5.5-6 oz
    R: float = 0.028575  # m; WPA ball diameter 2.25 in
    u_s: float = 0.2  # sliding friction ball-cloth (Marlow, "The Physics of Pocket Billiards")
    u_r: float = 0.01  # rolling resistance: a rolling ball decelerates at u_r * g
    u_sp: float = 0.0127  # spinning coefficient: z-spin decays at 5 u_sp g / (2 R) (pooltool)
    e_b: float = 0.95  # ball-ball normal restitution (Alciatore TP A-5 range 0.92-0.98)
    e_c: float = 0.85  # ball-cushion normal restitution
    f_c: float = 0.2  # ball-cushion friction
    g: float = 9.81  # m/s^2


@dataclass(frozen=True)
class CueParams:
    """Cue stick (pooltool's default "Predator" cue)."""

    M: float = 0.567  # kg, cue mass (Alciatore TP A-30)
    end_mass: float = 0.0056699  # kg, effective end mass for squirt (Alciatore TP A-31)
    squirt: bool = True  # deflect the launch direction by the squirt angle


@dataclass(frozen=True)
class PhysicsParams:
    """Everything the event kernel needs besides the table geometry."""

    ball: BallParams = field(default_factory=BallParams)
    cue: CueParams = field(default_factory=CueParams)
    # Ball-ball friction fit u_b = a + b exp(-c |v_rel|), Alciatore TP A-14.
    throw_a: float = 9.951e-3
    throw_b: float = 0.108
    throw_c: float = 1.088
    ball_ball: str = "frictional_inelastic"
    cushion: str = "stronge_compliant"
    # Stronge compliant impact: ratio of tangential to normal contact frequency, in (1, 2).
    omega_ratio: float = 1.8
    # Height of the cushion nose above the cloth (m); the contact point of every cushion model.
    cushion_height: float = 0.036576
    # Contact geometry of rails and jaws, the same for detection and response (CUSHION_GEOMETRIES).
    cushion_geometry: str = "pooltool"
    # Safety cap on events per shot; a shot that reaches it is flagged ``truncated``.
    max_events: int = 4000
    # A cue-tip offset with a^2 + b^2 above this square is a miscue (0.6 R is the usual limit).
    miscue_radius: float = 0.6

    def __post_init__(self):
        _check_numbers(self)
        if self.ball_ball not in BALL_BALL_MODELS:
            raise ConfigError(f"ball_ball model must be one of {BALL_BALL_MODELS}")
        if self.cushion not in CUSHION_MODELS:
            raise ConfigError(f"cushion model must be one of {CUSHION_MODELS}")
        if self.cushion_geometry not in CUSHION_GEOMETRIES:
            raise ConfigError(f"cushion_geometry must be one of {CUSHION_GEOMETRIES}")
        if not 1.0 < self.omega_ratio < 2.0:
            raise ConfigError("omega_ratio must lie in (1, 2)")
        b, c = self.ball, self.cue
        if not (b.R > 0 and b.m > 0 and b.g > 0 and 0 < b.e_b <= 1 and 0 < b.e_c <= 1):
            raise ConfigError("ball parameters must be positive and restitutions in (0, 1]")
        # Sliding and rolling friction stop every ball; without them no shot would end.
        for name in ("u_s", "u_r"):
            if not getattr(b, name) > 0:
                raise ConfigError(f"ball.{name} must be > 0, not {getattr(b, name)}")
        for name in ("u_sp", "f_c"):
            if not getattr(b, name) >= 0:
                raise ConfigError(f"ball.{name} must be >= 0, not {getattr(b, name)}")
        for name in ("throw_a", "throw_b", "throw_c"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"{name} must be >= 0, not {getattr(self, name)}")
        if not (c.M > 0 and c.end_mass > 0):
            raise ConfigError(f"cue.M and cue.end_mass must be > 0, not {c.M} and {c.end_mass}")
        if not b.R <= self.cushion_height < 2 * b.R:
            raise ConfigError("cushion_height must lie in [R, 2R)")
        if not is_whole(self.max_events):
            raise ConfigError(f"max_events must be a whole number, not {self.max_events!r}")
        if not 1 <= self.max_events <= MAX_EVENTS_LIMIT:
            raise ConfigError(
                f"max_events must lie in [1, {MAX_EVENTS_LIMIT}], not {brief(self.max_events)}"
            )
        if not 0 < self.miscue_radius <= 1:
            raise ConfigError(f"miscue_radius must lie in (0, 1], not {self.miscue_radius}")

    @property
    def cushion_clearance(self) -> float:
        """Horizontal distance (m) from a ball's centre to a nose edge (a rail line, or a jaw
        circle) when they touch: the nearest a resting ball can be to a cushion.

        Nose edges are at height h. pooltool 0.6.0 detects contact with the centre at R
        (horizontally) from a rail line, R + r from a jaw circle, and takes the normal from the
        rail line, or the jaw's centre, to the ball centre. "exact": the centre is at R from the
        edge in 3-D, so sqrt(R^2 - (h - R)^2) from it horizontally; the normal is radial.
        """
        R = self.ball.R
        if self.cushion_geometry == "exact":
            return float(np.sqrt(R**2 - (self.cushion_height - R) ** 2))
        return R

    def replace(self, **kw) -> "PhysicsParams":
        return replace(self, **kw)

    def to_dict(self) -> dict:
        return asdict(self)

    def pack(self) -> np.ndarray:
        """The flat float64 vector the kernel reads (layout in physics/kernels/layout.py)."""
        b, c = self.ball, self.cue
        p = np.zeros(L.P_SIZE, dtype=np.float64)
        p[L.P_R], p[L.P_M], p[L.P_G] = b.R, b.m, b.g
        p[L.P_US], p[L.P_UR], p[L.P_USP] = b.u_s, b.u_r, b.u_sp
        p[L.P_EB], p[L.P_EC], p[L.P_FC] = b.e_b, b.e_c, b.f_c
        p[L.P_CUE_M], p[L.P_END_M], p[L.P_SQUIRT] = c.M, c.end_mass, float(c.squirt)
        p[L.P_TA], p[L.P_TB], p[L.P_TC] = self.throw_a, self.throw_b, self.throw_c
        p[L.P_BB_MODEL] = BALL_BALL_MODELS.index(self.ball_ball)
        p[L.P_CU_MODEL] = CUSHION_MODELS.index(self.cushion)
        p[L.P_OMEGA_RATIO] = self.omega_ratio
        exact = self.cushion_geometry == "exact"
        p[L.P_CU_DET] = self.cushion_clearance
        p[L.P_CU_DZ] = self.cushion_height - b.R
        p[L.P_CU_JAW_C] = 0.0 if exact else 1.0
        p[L.P_MAX_EVENTS] = self.max_events
        return p


DEFAULT = PhysicsParams()
