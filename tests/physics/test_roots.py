"""The contact root finder against brute force: the pieces it skips without refining (where f
cannot reach 0) and the contacts it does not seek (after ``T_reject``) never hide a contact."""

import numpy as np
import pytest

from ninepool_ti.physics import runtime
from ninepool_ti.physics.kernels import layout as L

GRID = 20001


def _cases(rng, m):
    """m paths p(t) = A t^2 + B t + C that pass near distance D of 0 around a time t_c: at
    t_c the relative position is D (1 + gap) from 0, gap from -0.2 to 0.2, so about half touch
    and the rest pass close by, on straight (A = 0), decelerating and curving paths."""
    D = rng.choice([0.05715, 0.0572 + 0.01, 0.065], m)
    T = rng.uniform(0.05, 3.0, m)
    tc = T * rng.uniform(0.05, 1.2, m)
    A = rng.normal(0, 1.0, (m, 2)) * (rng.random((m, 1)) < 0.7)
    B = rng.normal(0, 2.0, (m, 2))
    ang = rng.uniform(0, 2 * np.pi, m)
    gap = rng.uniform(-0.2, 0.2, m)
    pc = (D * (1 + gap))[:, None] * np.stack([np.cos(ang), np.sin(ang)], 1)
    C = pc - B * tc[:, None] - A * (tc**2)[:, None]
    return A, B, C, D, T


def _probe(A, B, C, D, T, T_reject):
    from roots_probe import first_contacts

    runtime.init()
    cases = np.ascontiguousarray(np.column_stack([A, B, C, D, T, T_reject]), np.float64)
    out = np.zeros(len(cases))
    first_contacts(cases, out)
    return out


def _f(A, B, C, D, t):
    p = (A[:, None] * t[..., None] + B[:, None]) * t[..., None] + C[:, None]
    return (p * p).sum(-1) - (D**2)[:, None]


@pytest.fixture(scope="module")
def paths():
    rng = np.random.default_rng(2026)
    A, B, C, D, T = _cases(rng, 4000)
    keep = (C * C).sum(1) > D**2 * 1.0001  # apart at t = 0: a contact is a falling root
    A, B, C, D, T = A[keep], B[keep], C[keep], D[keep], T[keep]
    t = np.linspace(0, 1, GRID)[None, :] * T[:, None]
    f = _f(A, B, C, D, t)
    return A, B, C, D, T, t, f


def test_first_contact_finds_every_contact_brute_force_sees(paths):
    A, B, C, D, T, t, f = paths
    res = _probe(A, B, C, D, T, T)
    inside = f < -1e-9 * (D**2)[:, None]  # clearly touching at a grid time
    hit = inside.any(1)
    assert 0.3 < hit.mean() < 0.8  # both kinds are tested
    first_in = np.where(hit, t[np.arange(len(t)), inside.argmax(1)], np.inf)
    # Every contact brute force sees is found, no later than its first touching grid time.
    assert np.all(res[hit] <= first_in[hit] + 1e-12)
    # A found contact is a root of f in [0, T], and nothing touches before it.
    found = res < L.INF
    assert np.all(res[found] <= T[found])
    fr = _f(A[found], B[found], C[found], D[found], res[found][:, None])[:, 0]
    assert np.all(np.abs(fr) <= 1e-9 * D[found] ** 2)
    before = t[found] < res[found][:, None] - 1e-9
    assert not np.any(inside[found] & before)
    # No contact where brute force's minimum is clearly above 0.
    clear = f.min(1) > 1e-6 * D**2
    assert clear.sum() > 100 and np.all(res[clear] >= L.INF)


def test_a_contact_is_sought_up_to_t_reject_and_found_the_same(paths):
    A, B, C, D, T, _, _ = paths
    full = _probe(A, B, C, D, T, T)
    rng = np.random.default_rng(7)
    Tr = T * rng.uniform(0.0, 1.0, len(T))
    part = _probe(A, B, C, D, T, Tr)
    before = full <= Tr
    assert before.sum() > 100 and (~before & (full < L.INF)).sum() > 100
    # Before T_reject: the same root to the bit (the bracket is still [0, T]).
    assert np.array_equal(part[before], full[before])
    # After it: either not sought (INF) or the same root.
    after = ~before
    assert np.all((part[after] >= L.INF) | (part[after] == full[after]))
    assert (part[after & (full < L.INF)] >= L.INF).mean() > 0.5
