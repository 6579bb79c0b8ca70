"""PhysicsParams refuses numbers the kernel would turn into silent garbage."""

import numpy as np
import pytest

from ninepool_ti import PhysicsParams, simulate_shots
from ninepool_ti.errors import ConfigError
from ninepool_ti.physics import BallParams, CueParams


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: PhysicsParams(ball=BallParams(u_s=float("nan"))), "ball.u_s must be finite"),
        (lambda: PhysicsParams(ball=BallParams(u_s=-0.2)), "ball.u_s must be > 0"),
        (lambda: PhysicsParams(ball=BallParams(u_r=0.0)), "ball.u_r must be > 0"),
        (lambda: PhysicsParams(ball=BallParams(f_c=-1e-3)), "ball.f_c must be >= 0"),
        (lambda: PhysicsParams(ball=BallParams(m=float("inf"))), "ball.m must be finite"),
        (lambda: PhysicsParams(throw_a=float("nan")), "throw_a must be finite"),
        (lambda: PhysicsParams(throw_b=-0.1), "throw_b must be >= 0"),
        (lambda: PhysicsParams(cue=CueParams(M=-0.5)), "cue.M and cue.end_mass must be > 0"),
        (lambda: PhysicsParams(cue=CueParams(squirt="no")), "cue.squirt must be true or false"),
        (lambda: PhysicsParams(max_events=0), "max_events must lie in \\[1, 2147483647\\]"),
        (lambda: PhysicsParams(max_events=-1), "max_events must lie in"),
        (lambda: PhysicsParams(max_events=2**70), "max_events must lie in"),
        (lambda: PhysicsParams(throw_a=10**400), "throw_a must be finite"),
        (lambda: PhysicsParams(max_events=2.5), "max_events must be a whole number"),
        (lambda: PhysicsParams(miscue_radius=float("nan")), "miscue_radius must be finite"),
        (lambda: PhysicsParams(miscue_radius=0.0), "miscue_radius must lie in"),
        (lambda: PhysicsParams(omega_ratio="1.8"), "omega_ratio must be a number"),
        (lambda: PhysicsParams(ball={"u_s": 0.2}), "ball and cue must be a BallParams"),
        (lambda: PhysicsParams().replace(throw_c=float("-inf")), "throw_c must be finite"),
    ],
)
def test_bad_numbers_are_refused_naming_the_field(make, message):
    with pytest.raises(ConfigError, match=message):
        make()


def test_legal_edges_still_simulate():
    """No side friction, no throw, one event allowed: accepted, and the one event is the
    strike (the shot is cut there and flagged)."""
    p = PhysicsParams(ball=BallParams(f_c=0.0, u_sp=0.0), throw_a=0, throw_b=0, max_events=1)
    b = np.zeros((1, 10, 2))
    on = np.zeros((1, 10), bool)
    b[0, 0], b[0, 1] = (0.81, 0.93), (0.96, 1.47)
    on[0, :2] = True
    r = simulate_shots(b, on, np.array([[1.5, 74.5, 0, 0, 0]]), params=p)
    assert r.n_events[0] == 1 and r.truncated[0]
