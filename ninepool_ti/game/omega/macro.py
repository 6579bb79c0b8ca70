"""Macro records: one aiming path (``Macro``) and a lazy sequence of them (``MacroSet``).

A macro is an aiming path (the paper, §III-A): the polyline the cue ball travels to the ball on
and the ball on (or a ball it sends) travels to a pocket, with the aim phi that starts it, and a
difficulty (lower is easier).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ninepool_ti.physics import DEFAULT, POCKET_IDS

KINDS = ("direct", "bank", "kick", "combo", "safe", "sweep")  # sweep: omega.sweep
KERNEL_KINDS = ("direct", "bank", "kick", "combo")  # aim_kernel's candidate blocks
MAX_POINTS = 6


@dataclass
class Macro:
    """One aiming path. Angles in degrees, distances in metres."""

    kind: str
    pocket: int  # index into table.POCKET_IDS, -1 for safe hits
    phi: float  # cue aim (deg, counter-clockwise from +x)
    cut: float  # cut angle at the first object ball (deg)
    d_cue: float  # cue-ball travel to contact
    d_obj: float  # object-ball travel to the pocket
    difficulty: float
    path: np.ndarray  # [K, 2] polyline: cue ball -> contact -> (rail) -> pocket
    target: int  # ball on (the first ball to hit)
    via: int = -1  # for combos: the ball that drops
    speed: float = 0.0  # stick speed (m/s) of a shot found by simulation (sweep), else 0

    @property
    def name(self) -> str:
        p = POCKET_IDS[self.pocket] if self.pocket >= 0 else "-"
        return f"{self.kind}:{p}" + (f"/{self.via}" if self.via >= 0 else "")


def _angle(v):
    return np.degrees(np.arctan2(v[..., 1], v[..., 0])) % 360.0


class _Columns:
    """The kernel path's feasible macros of a whole batch, grouped by state and easiest first
    within a state: ``difficulty`` [m] in that order; the rest (path points, first aim
    segment, candidate table rows, cut, d_cue, d_obj, all [n] in candidate order, ``order``
    [m] picking the kept rows) is put in that order only when a Macro is first built."""

    __slots__ = ("difficulty", "_raw", "_lists", "_pts", "_phi")

    def __init__(self, order, difficulty, *raw):
        self.difficulty = difficulty
        difficulty.flags.writeable = False  # shared by the batch's sets: read only
        self._raw = (order, *raw)
        self._lists = None
        self._pts = None
        self._phi = None

    @property
    def phi(self) -> np.ndarray:
        """[m] every macro's aim, easiest first within a state (read-only; worked out once for
        the batch: the numbers its Macro objects carry)."""
        if self._phi is None:
            order, v0 = self._raw[0], self._raw[2]
            self._phi = _angle(v0[order])
            self._phi.flags.writeable = False
        return self._phi

    def macros(self, lo: int, hi: int, target: int) -> list:
        """Macro objects of rows lo..hi-1 (Python numbers: one tolist for the whole batch)."""
        if self._lists is None:
            order, pts, v0, cand, cut, d_cue, d_obj = self._raw
            self._pts = pts[order]
            c = cand[order]
            phi = self.phi
            self._lists = [
                a.tolist()
                for a in (
                    c[:, 0],
                    c[:, 1],
                    c[:, 2],
                    c[:, 3],
                    phi,
                    cut[order],
                    d_cue[order],
                    d_obj[order],
                    self.difficulty,
                )
            ]
            self._raw = None
        kd, pw, vw, nw, ph, cu, dc, do, df = self._lists
        pts = self._pts
        return [
            Macro(
                KERNEL_KINDS[kd[i]],
                pw[i],
                ph[i],
                cu[i],
                dc[i],
                do[i],
                df[i],
                pts[i, : nw[i]].copy(),
                target,
                vw[i],
            )
            for i in range(lo, hi)
        ]


class MacroSet(Sequence):
    """Omega(s) of one state, as ``macros_batch(..., lazy=True)`` returns it from the kernel
    path: a read-only sequence of Macro, easiest first, whose objects are built on first
    access. ``difficulties`` [len] reads the difficulties without building them. Slices
    are lists; equality is identity (as for lists of Macro, whose paths are arrays, it would
    be ambiguous); it pickles as a list."""

    __slots__ = ("_cols", "_lo", "_hi", "_target", "_items")

    def __init__(self, cols: _Columns, lo: int, hi: int, target: int):
        self._cols, self._lo, self._hi, self._target = cols, lo, hi, target
        self._items = None

    @property
    def difficulties(self) -> np.ndarray:
        """[len] the difficulties, easiest first (a read-only view)."""
        return self._cols.difficulty[self._lo : self._hi]

    @property
    def phis(self) -> np.ndarray:
        """[len] the aims (deg), easiest first (a read-only view), without building the
        objects."""
        return self._cols.phi[self._lo : self._hi]

    @property
    def kind_codes(self) -> np.ndarray:
        """[len] each macro's kind as an index into ``KERNEL_KINDS``, easiest first, without
        building the objects."""
        cols, lo, hi = self._cols, self._lo, self._hi
        if cols._raw is not None:  # not built yet: read the candidate rows' kind column
            order, cand = cols._raw[0], cols._raw[3]
            return np.asarray(cand[order[lo:hi], 0], dtype=np.int64)
        return np.asarray(cols._lists[0][lo:hi], dtype=np.int64)

    def _list(self) -> list:
        if self._items is None:
            self._items = self._cols.macros(self._lo, self._hi, self._target)
        return self._items

    def __len__(self) -> int:
        return self._hi - self._lo

    def __getitem__(self, i):
        return self._list()[i]

    def __iter__(self):
        return iter(self._list())

    def __repr__(self) -> str:
        return f"MacroSet({self._list()!r})"

    def __reduce__(self):
        # Pickled (or deep-copied) as the plain list of its macros, not with the whole
        # batch's columns.
        return (list, (self._list(),))


def difficulties(macros) -> np.ndarray:
    """[len(macros)] the difficulties of a sequence of Macro (a ``MacroSet``'s without
    building its objects)."""
    d = getattr(macros, "difficulties", None)
    if d is not None:
        return d
    return np.array([m.difficulty for m in macros], dtype=np.float64)


def phis(macros) -> np.ndarray:
    """[len(macros)] the aims (deg) of a sequence of Macro (a ``MacroSet``'s without building
    its objects)."""
    p = getattr(macros, "phis", None)
    if p is not None:
        return p
    return np.array([m.phi for m in macros], dtype=np.float64)


def kind_codes(macros) -> np.ndarray:
    """[len(macros)] each macro's kind as an index into ``KERNEL_KINDS`` (a ``MacroSet``'s
    without building its objects); ``len(KERNEL_KINDS)`` for any other kind (a safety)."""
    k = getattr(macros, "kind_codes", None)
    if k is not None:
        return k
    other = len(KERNEL_KINDS)
    return np.array(
        [KERNEL_KINDS.index(m.kind) if m.kind in KERNEL_KINDS else other for m in macros],
        dtype=np.int64,
    )


def natural_speed(macro: Macro, arrive: float = 0.5, params=DEFAULT) -> float:
    """A cue speed V0 (m/s) that brings the pocketed ball to the pocket at about ``arrive``
    m/s. Rolling costs 2 u_r g per metre of v^2; a ball struck or hit without spin keeps 5/7
    of its speed once it rolls; the impact passes (1 + e)/2 cos(cut) of the cue ball's speed;
    TP A-30 turns ball speed into stick speed (centre hit)."""
    if macro.speed > 0:  # a sweep macro carries the speed it was found at
        return float(macro.speed)
    b = params.ball
    loss = 2 * b.u_r * b.g
    if macro.kind == "safe":
        v_imp = 1.0
    else:
        v_obj = 7 / 5 * np.sqrt(arrive**2 + loss * macro.d_obj)
        v_imp = v_obj / ((1 + b.e_b) / 2 * max(np.cos(np.radians(macro.cut)), 0.2))
        if macro.kind in ("bank", "kick"):
            v_imp *= 1.3  # a rail returns about e_c of the normal speed
        if macro.kind == "combo":
            v_imp *= 1.5
    v_cue = 7 / 5 * np.sqrt(v_imp**2 + loss * macro.d_cue)
    v0 = v_cue * (1 + b.m / params.cue.M) / 2
    return float(np.clip(v0, 0.3, 6.5))
