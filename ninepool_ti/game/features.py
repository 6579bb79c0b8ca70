"""The network's input planes (the paper's Table I and Fig. 1), drawn with OpenCV (numpy).

Ten planes of ``H x W`` = 125 x 62 pixels, float32 in [0, 1], in ``PLANE_NAMES`` order:

  0 cue ball            1 ball on (the lowest object ball on the table)
  2, 3, 4 the next three object balls after the ball on, one plane each (empty when absent)
  5 all balls on the table (the cue ball included)
  6 the aiming path of the macro (its polyline)
  7 the straight paths from the final ball (the 9) to the six pocket targets
  8 the cushion contour (nose segments and jaws)   9 the pockets (filled circles)

Orientation: rows run along the table's long axis y with the foot rail (y = l) at the top
(row 0 is the foot end) and the head rail at the bottom; columns run across x, x = 0 at the
left. This is the same picture as ``render.Canvas`` (and the paper's Fig. 5), shrunk.

Mapped area: one scale for both axes (balls stay round). The 62 columns span the cushion-nose
rectangle widened on each side by the corner pockets' overhang (the corner pocket circles and
the side pockets' centres lie inside; the outer part of the side pocket circles is clipped);
the 125 rows are centred on the table, so a slightly larger margin lies beyond the foot and
head rails. On the 9-ft table that is 42.7 px per metre, a ball radius of 1.22 px.
``to_pixels`` gives the map: pixel (row r, column c) is centred on integer coordinates.

Balls are discs of radius R with anti-aliased edges: each pixel holds the fraction of its area
the disc covers. The discs come from a bank of templates (drawn once with OpenCV at 16x and
area-averaged down, for 8 x 8 sub-pixel offsets) stamped with numpy for all states at once
(a few states: one slice each, the same additions).
Lines are OpenCV anti-aliased polylines at sub-pixel precision. The static planes (8, 9) are
drawn once per table (16x supersampled) and cached.

``state_planes`` returns all ten planes with plane 6 zero; ``features`` fills plane 6 with each
macro's path, sharing the state planes among a state's macros.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ninepool_ti.errors import InputError, NinepoolError
from ninepool_ti.game.omega.geometry import pocket_targets
from ninepool_ti.physics.kernels import layout as L
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.table import POCKET_IDS, Table, make_table

H, W = 125, 62
PLANE_NAMES = (
    "cue ball",
    "ball on",
    "next ball 1",
    "next ball 2",
    "next ball 3",
    "all balls",
    "aiming path",
    "9-ball to pockets",
    "cushions",
    "pockets",
)
N_PLANES = len(PLANE_NAMES)
P_CUE, P_ON, P_NEXT, P_ALL, P_PATH, P_NINE, P_CUSHION, P_POCKET = 0, 1, 2, 5, 6, 7, 8, 9
CORNERS = (0, 1, 4, 5)  # corner pockets in POCKET_IDS order
SUB = 8  # sub-pixel offsets per axis in the disc template bank
SUPER = 16  # supersampling factor for templates and static planes
SHIFT = 4  # OpenCV fractional bits for sub-pixel drawing
ONE = 1 << SHIFT


@dataclass(frozen=True)
class PlaneGrid:
    """The metres-to-plane map of one table: column = (x - x0) s - 1/2, row = (y0 - y) s - 1/2."""

    scale: float  # pixels per metre
    x0: float  # x at the left edge of column 0
    y0: float  # y at the top edge of row 0 (beyond the foot rail)
    r_px: float  # ball radius in pixels

    def to_pixels(self, xy) -> np.ndarray:
        """Continuous (column, row) [..., 2] of table points xy [..., 2]; integers are pixel
        centres."""
        xy = np.asarray(xy, dtype=np.float64)
        c = (xy[..., 0] - self.x0) * self.scale - 0.5
        r = (self.y0 - xy[..., 1]) * self.scale - 0.5
        return np.stack([c, r], -1)


def plane_grid(table: Table | None = None, R: float = DEFAULT.ball.R) -> PlaneGrid:
    """The plane map of ``table`` (see the module docstring for the area it covers)."""
    t = table or make_table("9ft")
    pk = t.pockets[list(CORNERS)]
    over = np.maximum(-(pk[:, 0] - pk[:, 2]), pk[:, 0] + pk[:, 2] - t.w).max()
    margin = max(float(over), 0.0)
    scale = W / (t.w + 2 * margin)
    return PlaneGrid(scale, -margin, t.l / 2 + H / scale / 2, R * scale)


def to_pixels(xy, table: Table | None = None, R: float = DEFAULT.ball.R) -> np.ndarray:
    """Continuous plane coordinates (column, row) [..., 2] of table points xy [..., 2]."""
    return plane_grid(table, R).to_pixels(xy)


# ----- cached per-table drawing aids ----------------------------------------------------------
_CACHE: dict = {}


def _key(table: Table, R: float):
    return (
        table.name,
        table.w,
        table.l,
        table.linear.tobytes(),
        table.jaws.tobytes(),
        table.pockets.tobytes(),
        float(R),
    )


@dataclass(frozen=True)
class _Aids:
    grid: PlaneGrid
    templates: np.ndarray  # [SUB, SUB, T, T] disc coverage for sub-pixel offsets (row, col)
    half: int  # a template spans pixels -half..half around its base pixel
    static: np.ndarray  # [2, H, W] planes 8 and 9
    nine_targets: np.ndarray  # [6, 2] pocket targets in plane coordinates


def _fix(p) -> np.ndarray:
    """Plane coordinates -> OpenCV fixed-point integers (SHIFT fractional bits)."""
    return np.round(np.asarray(p) * ONE).astype(np.int32)


def _super(p) -> np.ndarray:
    """Plane coordinates -> supersampled fixed-point coordinates."""
    return _fix((np.asarray(p) + 0.5) * SUPER - 0.5)


def _disc_templates(r_px: float):
    half = int(np.ceil(r_px)) + 1
    t = 2 * half + 1
    out = np.zeros((SUB, SUB, t, t), np.float32)
    big = np.zeros((t * SUPER, t * SUPER), np.float32)
    # A filled OpenCV circle covers the pixels within about radius + 1/2: take that half off
    # so that each template's sum is the disc's area.
    rad = int(round((r_px * SUPER - 0.5) * ONE))
    for fr in range(SUB):
        for fc in range(SUB):
            big[:] = 0
            centre = _super([half + fc / SUB, half + fr / SUB])
            cv2.circle(big, tuple(int(v) for v in centre), rad, 1.0, -1, cv2.LINE_8, SHIFT)
            out[fr, fc] = cv2.resize(big, (t, t), interpolation=cv2.INTER_AREA)
    return np.clip(out, 0.0, 1.0), half


def _static_planes(table: Table, grid: PlaneGrid) -> np.ndarray:
    big = np.zeros((2, H * SUPER, W * SUPER), np.float32)
    cushions, pockets = big[0], big[1]
    for seg in table.linear:
        a = _super(grid.to_pixels(seg[:2]))
        b = _super(grid.to_pixels(seg[2:]))
        cv2.line(cushions, tuple(map(int, a)), tuple(map(int, b)), 1.0, SUPER, cv2.LINE_8, SHIFT)
    for x, y, r in table.jaws:
        c = _super(grid.to_pixels([x, y]))
        rad = max(int(round(r * grid.scale * SUPER * ONE)), ONE * SUPER // 2)
        cv2.circle(cushions, tuple(map(int, c)), rad, 1.0, -1, cv2.LINE_8, SHIFT)
    for x, y, r in table.pockets:
        c = _super(grid.to_pixels([x, y]))
        rad = int(round((r * grid.scale * SUPER - 0.5) * ONE))
        cv2.circle(pockets, tuple(map(int, c)), rad, 1.0, -1, cv2.LINE_8, SHIFT)
    out = np.stack([cv2.resize(p, (W, H), interpolation=cv2.INTER_AREA) for p in big])
    return np.clip(out, 0.0, 1.0).astype(np.float32)


def _aids(table: Table | None, R: float = DEFAULT.ball.R) -> _Aids:
    table = table or make_table("9ft")
    k = _key(table, R)
    hit = _CACHE.get(k)
    if hit is None:
        grid = plane_grid(table, R)
        tmpl, half = _disc_templates(grid.r_px)
        hit = _Aids(
            grid,
            tmpl,
            half,
            _static_planes(table, grid),
            grid.to_pixels(pocket_targets(table, R)),
        )
        _CACHE[k] = hit
    return hit


def static_planes(table: Table | None = None) -> np.ndarray:
    """[2, H, W] float32: the cushion contour (plane 8) and pockets (plane 9); read-only."""
    s = _aids(table).static
    s.flags.writeable = False
    return s


# ----- input checks ---------------------------------------------------------------------------
def _check_states(balls, on_table):
    balls = np.asarray(balls, dtype=np.float64)
    on = np.asarray(on_table)
    if balls.ndim != 3 or balls.shape[1:] != (L.NB, 2):
        raise InputError(f"balls must have shape [S, 10, 2], got {balls.shape}", field="balls")
    if on.shape != balls.shape[:2]:
        raise InputError(
            f"on_table must have shape [{balls.shape[0]}, 10], got {on.shape}", field="on_table"
        )
    on = on.astype(bool)
    bad = on & ~np.isfinite(balls).all(-1)
    if bad.any():
        s, b = np.argwhere(bad)[0]
        raise InputError("ball on the table has a non-finite position", s, f"balls.{b}")
    return np.where(on[..., None], balls, 0.0), on


def _path_array(p) -> np.ndarray:
    p = getattr(p, "path", p)
    a = np.asarray(p, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 2 or len(a) < 1 or not np.isfinite(a).all():
        raise InputError(f"an aiming path must be a finite [K, 2] array, got shape {a.shape}")
    return a


# ----- planes ---------------------------------------------------------------------------------
def ball_roles(on_table) -> np.ndarray:
    """[S, 10] the ball plane (0..4) each ball is drawn in besides plane 5, or -1.

    The cue ball goes to plane 0; object balls on the table by number: the lowest (the ball on)
    to plane 1, the next three to planes 2, 3, 4; the rest only to plane 5."""
    on = np.asarray(on_table, dtype=bool)
    rank = np.cumsum(on[:, 1:], axis=1)  # 1 for the ball on, 2.. for the following ones
    role = np.where(on[:, 1:] & (rank <= 4), rank, -1)
    cue = np.where(on[:, :1], P_CUE, -1)
    return np.concatenate([cue, role], axis=1)


# Up to this many states, each disc is stamped by slicing (a few microseconds each); beyond it,
# by one fancy-indexed addition per ball and plane over all states (whose fixed cost is larger).
_STAMP_LOOP_MAX = 6


def _stamp_each(plane, aids, base, frac, on, roles):
    """The discs of a few states, one slice at a time: the same additions, in the same order
    per pixel (plane 5 takes the balls in index order), as the batched stamping."""
    half = aids.half
    size = 2 * half + 1
    base, frac, roles = base.tolist(), frac.tolist(), roles.tolist()
    for s, on_s in enumerate(on.tolist()):
        for b in range(L.NB):
            if not on_s[b]:
                continue
            (c, r), (fc, fr) = base[s][b], frac[s][b]
            r0, c0 = r - half, c - half
            pr0, pc0 = max(0, -r0), max(0, -c0)
            pr1, pc1 = min(size, H - r0), min(size, W - c0)
            if pr1 <= pr0 or pc1 <= pc0:
                continue
            patch = aids.templates[fr, fc, pr0:pr1, pc0:pc1]
            rows, cols = slice(r0 + pr0, r0 + pr1), slice(c0 + pc0, c0 + pc1)
            plane(P_ALL)[s, rows, cols] += patch
            if roles[s][b] >= 0:
                plane(roles[s][b])[s, rows, cols] += patch


def _stamp_batched(out, channels_last, aids, base, frac, on, roles):
    """The discs of all states, one fancy-indexed addition per ball and plane."""
    flat = out.reshape(-1)
    offs = np.arange(-aids.half, aids.half + 1)
    for b in range(L.NB):
        s = np.nonzero(on[:, b])[0]
        if len(s) == 0:
            continue
        patch = aids.templates[frac[s, b, 1], frac[s, b, 0]]  # [n, T, T]
        rows = base[s, b, 1, None] + offs  # [n, T]
        cols = base[s, b, 0, None] + offs
        ok = ((rows >= 0) & (rows < H))[:, :, None] & ((cols >= 0) & (cols < W))[:, None, :]
        pixel = rows[:, :, None] * W + cols[:, None, :]
        # One stamp per state and plane here, so fancy-index addition has no duplicates.
        for k in (np.full(len(s), P_ALL), roles[s, b]):
            keep = k >= 0
            if not keep.any():
                continue
            if channels_last:
                idx = (s * (H * W))[:, None, None] + pixel
                idx = idx * N_PLANES + k[:, None, None]
            else:
                idx = ((s * N_PLANES + k) * (H * W))[:, None, None] + pixel
            m = ok & keep[:, None, None]
            flat[idx[m]] += patch[m]


def state_planes(
    balls, on_table, table: Table | None = None, channels_last: bool = False, out=None
) -> np.ndarray:
    """float32 [S, 10, H, W]: every plane of S states; plane 6 (the macro's path) is zero.

    balls [S, 10, 2] (m), on_table [S, 10] bool. Drawn once per state; planes 8 and 9 are
    copies of the cached static planes. ``channels_last``: drawn as [S, H, W, 10] instead (the
    layout the net's convolutions take), the same numbers; ``out``: a C-contiguous float32
    array of that shape to draw into (``features`` passes its own rows)."""
    xy, on = _check_states(balls, on_table)
    aids = _aids(table)
    S = xy.shape[0]
    shape = (S, H, W, N_PLANES) if channels_last else (S, N_PLANES, H, W)
    if out is None:
        out = np.zeros(shape, np.float32)
    elif (
        not isinstance(out, np.ndarray)
        or out.dtype != np.float32
        or out.shape != shape
        or not out.flags.c_contiguous
    ):
        raise InputError(f"out must be a C-contiguous float32 {list(shape)} array")
    else:
        out.fill(0.0)
    if S == 0:
        return out
    # plane(k) is a view of plane k of every state, whatever the layout.
    plane = (lambda k: out[..., k]) if channels_last else (lambda k: out[:, k])
    if channels_last:
        out[..., P_CUSHION:] = aids.static.transpose(1, 2, 0)
    else:
        out[:, P_CUSHION:] = aids.static
    pix = aids.grid.to_pixels(xy)  # [S, 10, 2]
    q = np.round(pix * SUB).astype(np.int64)
    base, frac = q // SUB, q % SUB
    roles = ball_roles(on)
    if S <= _STAMP_LOOP_MAX:
        _stamp_each(plane, aids, base, frac, on, roles)
    else:
        _stamp_batched(out, channels_last, aids, base, frac, on, roles)
    np.minimum(plane(P_ALL), 1.0, out=plane(P_ALL))
    # Plane 7: the 9 to each pocket target.
    u8 = np.zeros((S, H, W), np.uint8)
    nine = _fix(pix[:, 9])
    tg = _fix(aids.nine_targets)
    # [S, 6, 2, 2]: per state, six two-point polylines from the 9 to each target.
    lines = np.empty((S, len(tg), 2, 2), np.int32)
    lines[:, :, 0] = nine[:, None]
    lines[:, :, 1] = tg
    for s in np.nonzero(on[:, 9])[0].tolist():
        cv2.polylines(u8[s], lines[s], False, 255, 1, cv2.LINE_AA, SHIFT)
    np.multiply(u8, np.float32(1 / 255), out=plane(P_NINE))
    return out


def macro_planes(paths, table: Table | None = None) -> np.ndarray:
    """float32 [M, H, W]: plane 6 for each aiming path ([K, 2] arrays or Macro objects)."""
    grid = _aids(table).grid
    u8 = np.zeros((len(paths), H, W), np.uint8)
    for m, p in enumerate(paths):
        pts = _fix(grid.to_pixels(_path_array(p))).reshape(-1, 1, 2)
        if len(pts) == 1:
            cv2.circle(u8[m], tuple(map(int, pts[0, 0])), ONE, 255, -1, cv2.LINE_AA, SHIFT)
        else:
            cv2.polylines(u8[m], [pts], False, 255, 1, cv2.LINE_AA, SHIFT)
    return u8 * np.float32(1 / 255)


def _macro_counts(macros_per_state, S: int) -> tuple:
    """(counts int64 [S], state_index int64 [M_total]): how many macros each state has, and
    each pair's state (a one-line error unless there is one list a state)."""
    if len(macros_per_state) != S:
        raise InputError(
            f"macros_per_state must hold one list per state ({S}), got {len(macros_per_state)}",
            field="macros",
        )
    counts = np.array([len(ms) for ms in macros_per_state], dtype=np.int64)
    return counts, np.repeat(np.arange(S, dtype=np.int64), counts)


def pair_planes(balls, on_table, macros_per_state, table: Table | None = None):
    """The inputs of every (state, macro) pair of S states, each state drawn once.

    balls [S, 10, 2], on_table [S, 10], macros_per_state: S lists of Macro (or [K, 2] paths).
    Returns (planes float32 [S', 10, H, W] of the S' states with macros, plane 6 empty;
    paths float32 [M_total, H, W], each pair's plane 6; rows int64 [M_total], each pair's row
    of ``planes``; state_index int64 [M_total], each pair's state): pair m's input is
    ``planes[rows[m]]`` with ``paths[m]`` as plane 6 (``features`` stacks them)."""
    balls, on_table = _check_states(balls, on_table)
    counts, state_index = _macro_counts(macros_per_state, balls.shape[0])
    used = counts > 0
    planes = state_planes(balls[used], on_table[used], table)
    rows = np.repeat(np.arange(len(planes), dtype=np.int64), counts[used])
    paths = macro_planes([m for ms in macros_per_state for m in ms], table)
    return planes, paths, rows, state_index


def features(
    balls, on_table, macros_per_state, table: Table | None = None, out=None, channels_last=False
):
    """Inputs for every (state, macro) pair of S states.

    balls [S, 10, 2], on_table [S, 10], macros_per_state: S lists of Macro (or [K, 2] paths).
    Returns (x float32 [M_total, 10, H, W], state_index int64 [M_total]): the pairs in order,
    state by state; row m is state ``state_index[m]``'s planes with macro m's path in plane 6.
    A state with no macros contributes no rows. ``out``: an optional float32 array of at least
    M_total rows to write into (a learner can reuse one buffer); x is then a view of it.
    ``channels_last``: x is the same [M_total, 10, H, W] array seen through a [M_total, H, W,
    10] one (``out`` then has that shape), the layout CPU convolutions run fastest on: torch
    takes it as a channels-last tensor without a copy. (A net whose first layer is linear can
    take ``pair_planes`` instead and skip the copies.)"""
    balls, on_table = _check_states(balls, on_table)
    counts, state_index = _macro_counts(macros_per_state, balls.shape[0])
    M = len(state_index)
    row = (H, W, N_PLANES) if channels_last else (N_PLANES, H, W)
    if out is None:
        x = np.empty((M, *row), np.float32)
    else:
        if (
            not isinstance(out, np.ndarray)
            or out.dtype != np.float32
            or out.shape[1:] != row
            or out.shape[0] < M
            or not out.flags.c_contiguous
        ):
            shape = ", ".join(map(str, row))
            raise InputError(f"out must be a C-contiguous float32 [>= {M}, {shape}] array")
        x = out[:M]
    used = counts > 0
    if np.all(counts[used] == 1):  # one pair per state (the learner's batches): drawn in place
        state_planes(balls[used], on_table[used], table, channels_last, out=x)
    else:  # pairs come state by state: each state drawn once, copied into its block of rows
        planes = state_planes(balls[used], on_table[used], table, channels_last)
        ends = np.cumsum(counts[used])
        for r in range(len(planes)):
            x[(ends[r - 1] if r else 0) : ends[r]] = planes[r]
    paths = macro_planes([m for ms in macros_per_state for m in ms], table)
    if channels_last:
        x[..., P_PATH] = paths
        x = x.transpose(0, 3, 1, 2)
    else:
        x[:, P_PATH] = paths
    return x, state_index


# ----- picture --------------------------------------------------------------------------------
SHEET_SCALE = 3
SHEET_TITLE = 26  # pixels of title strip above the panels (names the macro drawn)
SHEET_LABEL = 18  # pixels of label strip above each panel
SHEET_PAD = 6


def sheet_size(scale: int = SHEET_SCALE) -> tuple:
    """(height, width) in pixels of a ``feature_sheet`` picture."""
    ph, pw = H * scale + SHEET_LABEL, W * scale
    return SHEET_TITLE + 2 * ph + 3 * SHEET_PAD, 5 * pw + 6 * SHEET_PAD


def _label(img, s: str, org, scale: float):
    cv2.putText(img, s, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)


def sheet_image(
    planes: np.ndarray, scale: int = SHEET_SCALE, title: str = "", path_name: str = ""
) -> np.ndarray:
    """BGR uint8 picture of ten planes [10, H, W]: ``title`` above a 2 x 5 grid of panels,
    each labelled "index: name" (the aiming path's with ``path_name`` too)."""
    planes = np.asarray(planes, dtype=np.float32)
    if planes.shape != (N_PLANES, H, W):
        raise InputError(f"planes must have shape [10, {H}, {W}], got {planes.shape}")
    hh, ww = sheet_size(scale)
    img = np.full((hh, ww, 3), 60, np.uint8)
    ph, pw = H * scale + SHEET_LABEL, W * scale
    if title:
        _label(img, title, (SHEET_PAD, SHEET_TITLE - 6), 0.55)
    for i, name in enumerate(PLANE_NAMES):
        r0 = SHEET_TITLE + SHEET_PAD + (i // 5) * (ph + SHEET_PAD)
        c0 = SHEET_PAD + (i % 5) * (pw + SHEET_PAD)
        g = np.round(np.clip(planes[i], 0, 1) * 255).astype(np.uint8)
        g = cv2.resize(g, (pw, H * scale), interpolation=cv2.INTER_NEAREST)
        img[r0 + SHEET_LABEL : r0 + ph, c0 : c0 + pw] = g[..., None]
        label = f"{i}: {name}" + (f" ({path_name})" if i == P_PATH and path_name else "")
        _label(img, label, (c0 + 2, r0 + 13), 0.4)
    return img


def feature_sheet(balls, on_table, macro, table: Table | None = None, path_png=None):
    """Draw the ten planes of one state and macro (or None: plane 6 empty) as a labelled
    2 x 5 sheet like the paper's Fig. 1, each panel scaled x3, under a title naming the macro
    of plane 6; write it to ``path_png`` if given. Returns the BGR image (``sheet_size()``
    pixels)."""
    balls = np.asarray(balls, dtype=np.float64)
    on = np.asarray(on_table)
    if balls.shape != (L.NB, 2) or on.shape != (L.NB,):
        raise InputError(
            f"feature_sheet takes one state: balls [10, 2], on_table [10]; got {balls.shape}, "
            f"{on.shape}"
        )
    planes = state_planes(balls[None], on[None], table)[0]
    if macro is not None:
        planes[P_PATH] = macro_planes([macro], table)[0]
        goal = (
            f"the {macro.target} to pocket {POCKET_IDS[macro.pocket]}"
            if macro.pocket >= 0
            else f"a safe hit on the {macro.target}"
        )
        title = f"plane 6 shows macro {macro.name}: {goal}"
    else:
        title = "no macro: plane 6 is empty"
    img = sheet_image(planes, title=title, path_name=macro.name if macro is not None else "")
    if path_png is not None:  # written by Python: a full disk is an OSError with its cause
        ok, data = cv2.imencode(".png", img)
        if not ok:
            raise NinepoolError(f"could not encode image {str(path_png)!r}")
        with open(path_png, "wb") as f:
            f.write(data.tobytes())
    return img
