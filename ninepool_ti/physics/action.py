"""The action space in one place: a shot is (V0, phi, theta, a, b).

V0 is the cue-stick speed (m/s), phi the aim in degrees counter-clockwise from +x, theta the
cue elevation in degrees, a and b the tip offsets as fractions of R (a = +1 the left edge seen
from behind the cue, b = +1 the top). Arrays of shots are [N, 5] in this order.
"""

from __future__ import annotations

import numpy as np

FIELDS = ("V0", "phi", "theta", "a", "b")
REQUIRED = ("V0", "phi")  # theta, a and b default to 0 in shot files
V0_MAX = 10.0  # m/s: faster than any human break (about 8-9 m/s cue speed)
V0_MIN_NOISY = 1e-3  # m/s: a perturbed stroke keeps a positive speed
THETA_MAX = 90.0  # degrees, exclusive: theta lies in [0, 90)
THETA_MAX_NOISY = 89.0  # degrees: a perturbed elevation stays below vertical
# Margins inside the miscue disc a^2 + b^2 <= r^2 (r = PhysicsParams.miscue_radius):
NOISE_MISCUE_MARGIN = 1e-9  # noise: just inside, so rounding cannot put a shot outside it
SEARCH_MISCUE_MARGIN = 1e-3  # the search's micros: a little inside, away from the edge


def inside_miscue(ab: np.ndarray, radius: float, margin: float) -> np.ndarray:
    """Tip offsets [N, 2] pulled radially inside radius * (1 - margin), in place; returns ab."""
    r = np.hypot(ab[:, 0], ab[:, 1])
    lim = radius * (1.0 - margin)
    over = r > lim
    ab[over] *= (lim / r[over])[:, None]
    return ab
