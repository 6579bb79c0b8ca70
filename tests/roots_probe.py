"""A probe kernel over ``kernels.roots.first_contact`` for tests/physics/test_roots.py (a
kernel must live in a real source file)."""

import taichi as ti

from ninepool_ti.physics.kernels.roots import first_contact


@ti.kernel
def first_contacts(cases: ti.types.ndarray(), out: ti.types.ndarray()):
    """cases [M, 9]: A (2), B (2), C (2), D, T, T_reject; out [M]: first_contact of each."""
    for m in range(cases.shape[0]):
        A = ti.Vector([cases[m, 0], cases[m, 1]])
        B = ti.Vector([cases[m, 2], cases[m, 3]])
        C = ti.Vector([cases[m, 4], cases[m, 5]])
        out[m] = first_contact(A, B, C, cases[m, 6], cases[m, 7], cases[m, 8])
