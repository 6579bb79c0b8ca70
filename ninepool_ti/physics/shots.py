"""The public batched shot API: ``simulate_shots`` (numpy in, numpy out, batch axis first).

Conventions (the same as pooltool's): SI units; a shot is (V0, phi, theta, a, b) as
``physics.action`` defines it. Ball index 0 is the cue ball, 1..9 the object balls.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ninepool_ti.errors import InputError, is_whole
from ninepool_ti.physics import runtime
from ninepool_ti.physics.action import FIELDS, THETA_MAX, V0_MAX
from ninepool_ti.physics.kernels import layout as L
from ninepool_ti.physics.kernels.simulate import simulate_kernel
from ninepool_ti.physics.noise import SEED_MAX, get_noise
from ninepool_ti.physics.params import DEFAULT, PhysicsParams
from ninepool_ti.physics.table import (
    BALL_IDS,
    PLACE_MESSAGES,
    PLACE_OK,
    Table,
    as_table,
)

_PAIRS = np.triu_indices(L.NB, 1)  # the 45 ball pairs (i < j)
OVERLAP_TOL = 1e-9  # m: touching balls (a frozen rack) may overlap by rounding only
DEFAULT_TRACE_LEN = 1024


@dataclass
class ShotResults:
    """Arrays describing N simulated shots (batch axis first).

    Motion states: 0 stationary, 1 spinning, 2 sliding, 3 rolling, 4 pocketed.
    Pocket ids index ``table.POCKET_IDS`` (lb, rb, lc, rc, lt, rt); -1 means none.
    """

    final_xy: np.ndarray  # [N, 10, 2] f64 final centres (pocketed balls: where they dropped)
    final_state: np.ndarray  # [N, 10] i8 final motion state (0 at rest or 4 pocketed; 1-3 in a
    #                          truncated shot: still moving when the event cap stopped it)
    on_table: np.ndarray  # [N, 10] bool still on the table at the end
    pocket: np.ndarray  # [N, 10] i8 pocket a ball dropped into during this shot, or -1
    pocket_time: np.ndarray  # [N, 10] f64 time it dropped (s), or -1
    first_hit: np.ndarray  # [N] i8 first object ball the cue ball touched, or -1
    first_hit_time: np.ndarray  # [N] f64 (s), or -1
    cushion_hits: np.ndarray  # [N, 10] i32 cushion (nose or jaw) contacts per ball
    rail_after_contact: np.ndarray  # [N, 10] i32 cushion contacts after the first cue-ball hit
    n_events: np.ndarray  # [N] i32 events resolved (collisions, transitions, pockets)
    n_ball_ball: np.ndarray  # [N] i32 ball-ball collisions
    t_total: np.ndarray  # [N] f64 time of the last event (s)
    truncated: np.ndarray  # [N] bool stopped at PhysicsParams.max_events with events to come:
    #                        final_xy and final_state are where the balls were then
    actions: Optional[np.ndarray] = None  # [N, 5] the actions simulated (after any noise)
    trace: Optional["Trace"] = None
    table: Optional[Table] = field(default=None, repr=False)
    params: Optional[PhysicsParams] = field(default=None, repr=False)

    def __len__(self):
        return self.final_xy.shape[0]

    @property
    def object_balls_to_rail(self) -> np.ndarray:
        """[N] number of distinct object balls that touched a cushion."""
        return (self.cushion_hits[:, 1:] > 0).sum(axis=1)

    @property
    def any_rail_after_contact(self) -> np.ndarray:
        """[N] some ball touched a cushion after the cue ball's first contact."""
        return (self.rail_after_contact > 0).any(axis=1)

    def pocketed(self, n: int) -> list:
        """Balls pocketed in shot n, in time order: [(ball index, pocket index, time)]."""
        idx = np.nonzero(self.pocket[n] >= 0)[0]
        out = [(int(b), int(self.pocket[n, b]), float(self.pocket_time[n, b])) for b in idx]
        return sorted(out, key=lambda x: (x[2], x[0]))


@dataclass
class Trace:
    """Ball states right after every event: the exact piecewise-polynomial paths.

    Between events k and k+1 each ball follows the analytic law of its motion state from
    ``states[n, k]`` (see ``trajectory.sample``).
    """

    times: np.ndarray  # [N, M] f64 event times (s)
    states: np.ndarray  # [N, M, 10, 8] x, y, vx, vy, wx, wy, wz, motion state
    events: np.ndarray  # [N, M, 3] i32 event kind, ball, other ball / -1 (kernels/layout.py)
    length: np.ndarray  # [N] i32 events recorded (capped at M; see ``overflow``)
    overflow: np.ndarray  # [N] bool more events than M happened


def validate(
    balls: np.ndarray,
    on_table: np.ndarray,
    actions: np.ndarray,
    table: Table,
    params: PhysicsParams,
    ids=None,
):
    """Raise InputError naming the shot and field for anything that cannot be simulated."""
    n = balls.shape[0]
    ids = range(n) if ids is None else ids
    bad = ~np.isfinite(actions)
    if bad.any():
        s, k = np.argwhere(bad)[0]
        raise InputError("must be a finite number", ids[s], f"action.{FIELDS[k]}")
    v0, theta = actions[:, 0], actions[:, 2]
    checks = [
        (v0 <= 0, "V0", "cue speed must be > 0 m/s"),
        (v0 > V0_MAX, "V0", f"cue speed must be at most {V0_MAX} m/s"),
        ((theta < 0) | (theta >= THETA_MAX), "theta", f"elevation must lie in [0, {THETA_MAX:g})"),
        (
            actions[:, 3] ** 2 + actions[:, 4] ** 2 > params.miscue_radius**2,
            "a",
            f"miscue: a^2 + b^2 must not exceed {params.miscue_radius**2:.2f}",
        ),
    ]
    if np.logical_or.reduce([c[0] for c in checks]).any():  # then find the first in this order
        for mask, fld, msg in checks:
            if mask.any():
                s = int(np.argmax(mask))
                raise InputError(msg, ids[s], f"action.{fld}")
    validate_positions(balls, on_table, table, params.ball.R, params.cushion_clearance, ids)


def validate_positions(balls, on_table, table: Table, R: float, clearance: float, ids=None):
    """Raise InputError naming the state and ball for a position no shot can start from:
    a ball on the table at a non-finite place, no cue ball, a ball where no ball can rest
    (``clearance``: ``PhysicsParams.cushion_clearance``), two balls overlapping."""
    ids = range(balls.shape[0]) if ids is None else ids
    finite = np.isfinite(balls).all(-1) | ~on_table
    if not finite.all():
        s, b = np.argwhere(~finite)[0]
        raise InputError("position must be finite", ids[s], f"balls.{BALL_IDS[b]}")
    if not on_table[:, 0].all():
        s = int(np.argmin(on_table[:, 0]))
        raise InputError("the cue ball must be on the table", ids[s], "balls.cue")
    # Where a ball can rest (Table.placement): inside the outline, at least the contact
    # distance from every nose and jaw, its centre outside the pocket circles.
    place = np.zeros(on_table.shape, np.int8)
    place[on_table] = table.placement(balls[on_table], clearance)
    if place.any():
        s, b = np.argwhere(place != PLACE_OK)[0]
        raise InputError(PLACE_MESSAGES[place[s, b]], ids[s], f"balls.{BALL_IDS[b]}")
    iu = _PAIRS
    diff = balls[:, iu[0]] - balls[:, iu[1]]
    d2 = np.einsum("npk,npk->np", diff, diff)
    both = on_table[:, iu[0]] & on_table[:, iu[1]]
    over = (d2 < (2 * R - OVERLAP_TOL) ** 2) & both
    if over.any():
        s, p = np.argwhere(over)[0]
        i, j = iu[0][p], iu[1][p]
        raise InputError(
            f"balls {BALL_IDS[i]} and {BALL_IDS[j]} overlap", ids[s], f"balls.{BALL_IDS[j]}"
        )


MAX_TRACE_LEN = 1 << 20  # points a ball's trace may keep (a shot has at most max_events)


def _check_options(params, seed, trace, trace_len) -> None:
    """simulate_shots' keyword arguments: one line naming the argument, before any work."""
    if not isinstance(params, PhysicsParams):
        raise InputError(f"params must be a PhysicsParams, not {params!r}", field="params")
    if not is_whole(seed) or not 0 <= seed <= SEED_MAX:
        raise InputError(f"seed must be a whole number in [0, 2**64), not {seed!r}", field="seed")
    if trace:
        if not is_whole(trace_len) or not 1 <= trace_len <= MAX_TRACE_LEN:
            raise InputError(
                f"trace_len must be a whole number in [1, {MAX_TRACE_LEN}], not {trace_len!r}",
                field="trace_len",
            )


def real_array(x) -> np.ndarray:
    """``x`` as float64 (an array of them as it is); TypeError or ValueError saying why for
    strings, complex numbers, objects and ragged lists, which numpy would coerce or refuse
    with its own words."""
    if isinstance(x, np.ndarray) and x.dtype == np.float64:
        return x
    a = np.asarray(x)
    if a.dtype.kind not in "biuf":
        raise TypeError(f"got {type(x).__name__} of dtype {a.dtype}")
    return a.astype(np.float64)


def _floats(x, field: str) -> np.ndarray:
    try:
        return real_array(x)
    except (TypeError, ValueError) as e:
        raise InputError(f"{field} must be real numbers: {e}", field=field) from None


def _shot_index(shot_index, n: int) -> np.ndarray:
    idx = np.asarray(shot_index)
    if idx.shape != (n,) or (n and (idx.dtype.kind not in "iu" or idx.min() < 0)):
        raise InputError(
            f"shot_index must be {n} whole numbers >= 0 (one per shot), got shape {idx.shape}"
            f" of {idx.dtype}",
            field="shot_index",
        )
    return idx.astype(np.int64)


def simulate_shots(
    balls,
    on_table,
    actions,
    *,
    noise=None,
    seed: int = 0,
    params: Optional[PhysicsParams] = None,
    table: Optional[Table] = None,
    trace: bool = False,
    trace_len: int = DEFAULT_TRACE_LEN,
    shot_index=None,
    validate_input: bool = True,
    ids=None,
) -> ShotResults:
    """Simulate N shots in one kernel launch.

    balls     float64 [N, 10, 2] ball centres (m); rows of balls off the table are ignored.
    on_table  bool [N, 10].
    actions   float64 [N, 5] (V0 m/s, phi deg, theta deg, a, b).
    noise     None, a model name ("fastfiz") or a ``noise.NoiseModel``: perturbs the actions,
              reproducibly from (seed, shot_index[n]) whatever N.
    shot_index  int [N] per-shot counters for the noise (default 0..N-1).
    table     a ``Table`` or a preset's name ("9ft", "7ft"); params a ``PhysicsParams``.
    trace     also return each ball's path (``ShotResults.trace``).
    Results of a shot do not depend on N, the thread count or run order.
    """
    params = DEFAULT if params is None else params
    table = as_table(table)  # the presets are made once per process
    _check_options(params, seed, trace, trace_len)
    balls = _floats(balls, "balls")
    actions = np.ascontiguousarray(_floats(actions, "action"))
    on_table = np.asarray(on_table, dtype=bool)
    if balls.ndim != 3 or balls.shape[1:] != (L.NB, 2):
        raise InputError(f"balls must have shape [N, 10, 2], got {balls.shape}", field="balls")
    n = balls.shape[0]
    if on_table.shape != (n, L.NB):
        raise InputError(f"on_table must have shape [{n}, 10], got {on_table.shape}")
    if actions.shape != (n, 5):
        raise InputError(f"actions must have shape [{n}, 5], got {actions.shape}", field="action")
    if ids is not None and len(ids) != n:
        raise InputError(f"ids must name the {n} shots, got {len(ids)}", field="ids")
    if validate_input:
        validate(balls, on_table, actions, table, params, ids)
    if noise is not None:
        model = get_noise(noise)
        idx = np.arange(n) if shot_index is None else _shot_index(shot_index, n)
        actions = model.apply(actions, seed=seed, shot_index=idx, params=params)
    runtime.init()
    now = runtime.current()
    fp = np.float64 if now["fp"] == "f64" else np.float32
    m = max(int(trace_len), 1) if trace else 1
    # The parameters (layout.P_*), then the table (layout.E_*); built once per (table, params)
    # and remembered for the last pair (hashing the parameters costs more than the check).
    last = _LAST_ENV
    if last[0] is table and last[1] is params and last[2].dtype == fp:
        env = last[2]
    else:
        env = table.kernel_env(params.pack, key=("physics", params), dtype=fp)
        _LAST_ENV[:] = [table, params, env]
    with _LOCK:
        buf = _Buffers.get(max(n, 1), fp)
        inp = buf.inp
        inp[:n, L.I_XY : L.I_ON] = balls.reshape(n, 2 * L.NB)
        inp[:n, L.I_ON : L.I_ACT] = on_table
        inp[:n, L.I_ACT :] = actions
        if trace:
            # Returned as they are, so new ones each call (most of a traced call's time is
            # filling these, not launching).
            tr_arrays = (
                np.zeros((n, m), fp),
                np.zeros((n, m, L.NB, 8), fp),
                np.zeros((n, m, 3), np.int32),
            )
        else:
            tr_arrays = buf.no_trace
        if n > 0:
            serial = runtime.serial_launch(n, now, SERIAL_MAX_SHOTS)
            stride = 1 if serial else runtime.task_stride(n, now)
            spread = 1 if serial else runtime.task_spread(n, now)
            _launch(serial, buf, n, env, tr_arrays, int(trace), stride, spread)
        out = _results(buf, n, trace, m, tr_arrays)
    return ShotResults(**out, actions=actions, table=table, params=params)


# Batches up to this many shots run serialised on the calling thread (CPU; 12 where Taichi's
# workers are not pinned, runtime.serial_max): on this project's 2-core machine, workers
# pinned, a parallel launch runs 3 or 4 shots at 0.93-0.98x a serial one and wins from 5
# (1.1x; 1.2x at 8) (docs/physics.md, "Small batches: the workers pinned").
SERIAL_MAX_SHOTS = 4

# Batches up to this many shots reuse the buffers below; larger ones (where a launch's fixed
# cost is negligible) get arrays of their own, freed after the call.
KEEP_MAX_SHOTS = 16384
_LOCK = threading.Lock()  # one caller at a time uses the kept buffers (Taichi is one-threaded)
_DIRECT = {}  # serial flag -> runtime.DirectLaunch of that kernel instance (or None: none)
_ENV_ADDR = [None, 0]  # the last env array and its address
_LAST_ENV = [None, None, np.zeros(0)]  # the last (table, params) and their env vector


class _Buffers:
    """The kernel's input, work and output arrays for up to ``cap`` shots, kept between calls
    (the kernel initialises every entry it reads, so nothing is cleared between shots); the
    results are copies. ``get`` hands out the kept set, grown (doubled) when a batch needs
    more."""

    NAMES = ("pt", "bs", "bi")  # the kernel's packed arrays (layout.py, BS_T...), env between
    kept = None

    def __init__(self, cap, fp):
        self.cap, self.fp = cap, fp
        shapes = dict(
            pt=((L.PT_SIZE,), fp),
            bs=((L.NB, L.BS_SIZE), fp),
            bi=((L.BI_ROWS, L.BI_SIZE), np.int32),
        )
        self.args = []  # (address, bytes per shot, shape of a shot's block)
        for name in self.NAMES:
            shape, dtype = shapes[name]
            a = _aligned_zeros((cap, *shape), dtype)
            setattr(self, name, a)
            self.args.append((a.ctypes.data, a.nbytes // cap, shape))
        self.inp = self.pt[:, L.PT_IN : L.PT_IN + L.I_SIZE]
        self.no_trace = (
            np.zeros((1, 1), fp),
            np.zeros((1, 1, L.NB, 8), fp),
            np.zeros((1, 1, 3), np.int32),
        )
        self.no_trace_args = [_direct_arg(a) for a in self.no_trace]

    @classmethod
    def get(cls, n, fp):
        kept = cls.kept
        if kept is not None and kept.cap >= n and kept.fp is fp:
            return kept
        if n > KEEP_MAX_SHOTS:
            return cls(n, fp)
        cap = n if kept is None or kept.fp is not fp else min(max(n, 2 * kept.cap), KEEP_MAX_SHOTS)
        cls.kept = cls(max(cap, 64), fp)
        return cls.kept

    def views(self, n):
        return [getattr(self, name)[:n] for name in self.NAMES]


def _aligned_zeros(shape, dtype, align=L.CACHE_LINE):
    """Zeros starting on a cache-line boundary (with layout's padding no two shots share one)."""
    nbytes = int(np.prod(shape)) * np.dtype(dtype).itemsize
    raw = np.zeros(nbytes + align, np.uint8)
    off = -raw.ctypes.data % align
    return raw[off : off + nbytes].view(dtype).reshape(shape)


def _direct_arg(a):
    return (a.ctypes.data, a.nbytes, a.shape)


def _launch(serial, buf, n, env, tr_arrays, trace, stride=1, spread=1):
    """One launch of the kernel instance ``serial`` over the first n rows of ``buf``."""
    direct = _DIRECT.get(serial)
    if direct is not None:
        if _ENV_ADDR[0] is not env:
            _ENV_ADDR[:] = [env, env.ctypes.data]
        args = [(addr, n * row, (n, *shape)) for addr, row, shape in buf.args]
        args.insert(1, (_ENV_ADDR[1], env.nbytes, env.shape))
        if tr_arrays is buf.no_trace:
            args += buf.no_trace_args
        else:
            args += [_direct_arg(a) for a in tr_arrays]
        direct(args, (trace, stride, spread))
        return
    views = buf.views(n)
    args = (views[0], env, *views[1:], *tr_arrays, trace, stride, spread, serial)
    with runtime.first_launch(("simulate", serial), simulate_kernel):
        simulate_kernel(*args)
    if serial not in _DIRECT:
        _DIRECT[serial] = runtime.DirectLaunch.build(simulate_kernel, args)


def _results(buf, n, trace, m, tr_arrays) -> dict:
    """ShotResults' arrays (copies: the buffers serve the next call) for the first n shots."""
    s = slice(0, n)
    o_i, o_s, o_f = buf.bi[s, : L.NB, L.BI_OUT :], buf.bi[s, L.NB], buf.pt[s, L.PT_OUT :]
    tr = None
    if trace:
        tr_t, tr_s, tr_e = tr_arrays
        tr = Trace(
            times=tr_t.astype(np.float64, copy=False),
            states=tr_s.astype(np.float64, copy=False),
            events=tr_e,
            length=np.minimum(o_s[:, L.S_TRACED], m),
            overflow=o_s[:, L.S_TRACED] > m,
        )
    state = o_i[:, :, 0].astype(np.int8)
    return dict(
        final_xy=buf.bs[s, :, :2].astype(np.float64),
        final_state=state,
        on_table=state != L.POCKETED,
        pocket=o_i[:, :, 1].astype(np.int8),
        pocket_time=o_f[:, : L.NB].astype(np.float64),
        first_hit=o_s[:, 1].astype(np.int8),
        first_hit_time=o_f[:, L.F_FIRST_HIT].astype(np.float64),
        cushion_hits=o_i[:, :, 2].copy(),
        rail_after_contact=o_i[:, :, 3].copy(),
        n_events=o_s[:, 0].copy(),
        n_ball_ball=o_s[:, 3].copy(),
        t_total=o_f[:, L.F_TOTAL].astype(np.float64),
        truncated=o_s[:, 2].astype(bool),
        trace=tr,
    )
