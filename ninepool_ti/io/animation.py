"""Replays: a game (or one shot) as an animation, and a whole game in one picture (Fig. 5).

``frames_for_records`` turns a list of ``game.ShotRecord`` (played with ``trace=True``) into
BGR frames; ``write_animation`` writes them as a GIF (Pillow) or an MP4 (OpenCV, mp4v).

Frames. Each frame is a ``render.Canvas`` of the table (foot rail at the top) under a caption
strip of ``CAPTION_H`` pixels: row 0 names the shot ("shot 3: player 1, 2-ball, legal, pots
2"), row 1 gives the time within the shot. On the table: the shot's aiming line (the macro's
path, dashed white, when the record has one; otherwise the cue direction phi, dashed grey, up
to the cushions), the cue ball's trace so far (solid light blue) and the balls at that
moment. A ball disappears once it drops (its motion state is "pocketed").

Timing. mode "event": one frame per traced event of each shot (the state right after it; the
first is the cue strike at t = 0), nothing else, so a shot gives ``trace.length`` frames.
mode "fps": frames every 1/fps s of simulated time from t = 0 to the shot's last event
(the one nearest the end is moved onto it, so each shot ends at rest): round(T fps) + 1 frames
for a shot of T seconds. Between events k and k+1 a ball follows the analytic law from
``states[k]`` (``trajectory.position_at``). ``hold`` adds that many seconds of still frames
after each shot (fps mode only). When the total exceeds ``max_frames`` an evenly spaced subset
is kept (the first and last frames included).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ninepool_ti.errors import NinepoolError
from ninepool_ti.game.rules import ball_on
from ninepool_ti.io.render import Canvas
from ninepool_ti.physics.kernels import layout as L
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.table import Table, make_table
from ninepool_ti.physics.trajectory import position_at

CAPTION_H = 40  # pixels of caption strip above the table in every frame
ANIMATION_SUFFIXES = (".gif", ".mp4")
MODES = ("event", "fps")
AIM_MACRO = (255, 255, 255)
AIM_PHI = (170, 170, 170)
TRACE = (230, 190, 110)  # the cue ball's trace in replay frames (light blue)
TRACE_STEP = 0.01  # s between samples of the cue-ball trace
# Per-shot colours (BGR) for the game picture.
SHOT_COLOURS = (
    (255, 255, 255),
    (0, 200, 255),
    (255, 160, 60),
    (80, 80, 255),
    (120, 255, 120),
    (255, 90, 220),
    (0, 140, 255),
    (255, 255, 0),
    (180, 120, 255),
    (60, 220, 180),
)


# ----- positions along a trace ----------------------------------------------------------------
def _trace_of(rec, i):
    res = getattr(rec, "results", None)
    tr = getattr(res, "trace", None)
    if tr is None:
        raise NinepoolError(f"record {i} has no trace: play the game with trace=True to replay it")
    return res, tr


def ball_positions(trace, n: int, times, params=None):
    """Centres [F, 10, 2] and visibility [F, 10] of shot ``n``'s balls at ``times`` [F] (s).

    A time at an event gives the state right after it; times past the last event give the
    final rest positions. Pocketed balls are not visible (their centres are where they
    dropped)."""
    params = params or DEFAULT
    k_len = int(trace.length[n])
    ev_t = trace.times[n, :k_len]
    st = trace.states[n, :k_len]
    ts = np.atleast_1d(np.asarray(times, dtype=np.float64))
    k = np.clip(np.searchsorted(ev_t, ts, side="right") - 1, 0, k_len - 1)
    xy = np.empty((len(ts), L.NB, 2))
    for kk in np.unique(k):
        sel = np.nonzero(k == kk)[0]
        dt = ts[sel] - ev_t[kk]
        for b in range(L.NB):
            xy[sel, b] = position_at(st[kk, b], dt, params)
    visible = np.round(st[k, :, 7]).astype(int) != L.POCKETED
    return xy, visible


def _frame_times(t_end: float, fps: float) -> np.ndarray:
    n = int(round(t_end * fps))
    ts = np.arange(n + 1) / fps
    ts[-1] = t_end
    return ts


# ----- captions -------------------------------------------------------------------------------
def caption(rec, i: int = 0) -> str:
    """One line naming a shot: number, shooter, ball on and the verdict."""
    before = rec.before
    num = int(getattr(before, "shot_number", i)) + 1
    who = int(getattr(before, "shooter", 0)) + 1
    on = int(ball_on(before.on_table))
    head = f"shot {num}: player {who}, "
    head += "break" if getattr(before, "is_break", False) else (f"{on}-ball" if on > 0 else "-")
    res = getattr(rec, "results", None)
    pots = []
    if res is not None and hasattr(res, "pocketed"):
        pots = [str(b) for b, _, _ in res.pocketed(0) if b > 0]
    pot = f", pots {' '.join(pots)}" if pots else ""
    v = getattr(rec, "verdict", None)
    if v is None:
        return head + pot
    if v.foul:
        out = f"foul: {v.foul.replace('_', ' ')}"
    else:
        out = "legal" + (pot if pots else ", no pot")
    if v.game_over:
        winner = who if v.winner == "shooter" else 3 - who
        out += f"; player {winner} wins"
    return f"{head}, {out}"


# ----- drawing --------------------------------------------------------------------------------
def _phi_ray(start, phi_deg, table: Table) -> np.ndarray:
    """From ``start`` along phi to the cushion-nose rectangle."""
    d = np.array([np.cos(np.radians(phi_deg)), np.sin(np.radians(phi_deg))])
    lims = []
    for ax, hi in ((0, table.w), (1, table.l)):
        if d[ax] > 1e-12:
            lims.append((hi - start[ax]) / d[ax])
        elif d[ax] < -1e-12:
            lims.append(-start[ax] / d[ax])
    s = max(min(lims), 0.0) if lims else 0.0
    return np.array([start, start + s * d])


def _aim_line(rec, table):
    macro = getattr(rec, "macro", None)
    if macro is not None and getattr(macro, "path", None) is not None:
        return np.asarray(macro.path, dtype=np.float64), AIM_MACRO
    action = getattr(rec, "action", None)
    if action is None:
        return None, None
    start = np.asarray(rec.before.balls[0], dtype=np.float64)
    return _phi_ray(start, float(np.asarray(action)[1]), table), AIM_PHI


def frame_pixel(xy, table: Table | None = None, px_per_m: float = 200.0) -> np.ndarray:
    """Pixel (column, row) in a replay frame of table points xy [..., 2]."""
    p = Canvas(table or make_table("9ft"), px_per_m).px(xy)
    p[..., 1] += CAPTION_H
    return p


def _caption_strip(width: int, lines) -> np.ndarray:
    strip = np.zeros((CAPTION_H, width, 3), np.uint8)
    for row, s in enumerate(lines):
        cv2.putText(
            strip,
            s,
            (6, 15 + 17 * row),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.42,
            (255, 255, 255),
            1,
            cv2.LINE_AA,
        )
    return strip


def frames_for_records(
    records,
    table: Table | None = None,
    mode: str = "event",
    fps: float = 30,
    px_per_m: float = 200,
    max_frames: int = 3000,
    hold: float = 0.0,
) -> list:
    """BGR uint8 frames [h, w, 3] replaying ``records`` (see the module docstring)."""
    table = table or make_table("9ft")
    if mode not in MODES:
        raise NinepoolError(f"unknown replay mode {mode!r}; choose one of {list(MODES)}")
    if not fps > 0:
        raise NinepoolError(f"fps must be > 0, got {fps}")
    if int(max_frames) < 1:
        raise NinepoolError(f"max_frames must be >= 1, got {max_frames}")
    # Frame plan: (record, time) pairs; event mode uses the event times themselves.
    plan = []
    for i, rec in enumerate(records):
        res, tr = _trace_of(rec, i)
        k_len = int(tr.length[0])
        if k_len < 1:
            raise NinepoolError(f"record {i} has an empty trace")
        t_end = float(tr.times[0, k_len - 1])
        if mode == "event":
            plan += [(i, float(tr.times[0, k]), k) for k in range(k_len)]
        else:
            ts = _frame_times(t_end, fps)
            ts = np.concatenate([ts, np.full(int(round(hold * fps)), t_end)])
            plan += [(i, float(t), None) for t in ts]
    if not plan:
        return []
    if len(plan) > max_frames:
        keep = np.unique(np.linspace(0, len(plan) - 1, int(max_frames)).round().astype(int))
        plan = [plan[j] for j in keep]
    base = Canvas(table, px_per_m)
    table_img = base.img.copy()
    frames = []
    cache = {}
    for i, t, k in plan:
        rec = records[i]
        if i not in cache:
            res, tr = _trace_of(rec, i)
            params = getattr(res, "params", None) or DEFAULT
            t_end = float(tr.times[0, int(tr.length[0]) - 1])
            grid = np.union1d(np.arange(0.0, t_end, TRACE_STEP), tr.times[0, : tr.length[0]])
            cxy, cvis = ball_positions(tr, 0, grid, params)
            aim, aim_col = _aim_line(rec, table)
            cache = {i: (res, tr, params, grid, cxy[:, 0], cvis[:, 0], aim, aim_col)}
        res, tr, params, grid, cue_xy, cue_vis, aim, aim_col = cache[i]
        if k is None:
            xy, vis = ball_positions(tr, 0, [t], params)
            xy, vis = xy[0], vis[0]
        else:  # exactly the state after event k (events may share a time)
            xy = tr.states[0, k, :, :2]
            vis = np.round(tr.states[0, k, :, 7]).astype(int) != L.POCKETED
        vis = vis & np.asarray(rec.before.on_table, bool)
        base.img = table_img.copy()
        if aim is not None:
            base.polyline(aim, aim_col, 1, dashed=True)
        past = (grid < t) & cue_vis
        pts = cue_xy[past]
        if vis[0]:
            pts = np.concatenate([pts, xy[:1]])
        base.polyline(pts, TRACE, 2)
        base.balls(xy, vis)
        strip = _caption_strip(base.img.shape[1], [caption(rec, i), f"t = {t:.2f} s"])
        frames.append(np.vstack([strip, base.img]))
    return frames


# ----- files ----------------------------------------------------------------------------------
def _check_frames(frames):
    if len(frames) == 0:
        raise NinepoolError("no frames to write")
    shape = frames[0].shape
    for f in frames:
        if f.shape != shape or f.dtype != np.uint8 or f.ndim != 3 or f.shape[2] != 3:
            raise NinepoolError("frames must be BGR uint8 [h, w, 3] images of one size")


def write_animation(frames, path, fps: float = 20):
    """Write BGR frames as ``.gif`` (Pillow, one shared 256-colour palette, looping forever;
    Pillow merges identical consecutive frames, adding up their durations) or ``.mp4``
    (OpenCV VideoWriter, fourcc mp4v). Returns the path."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in ANIMATION_SUFFIXES:
        raise NinepoolError(
            f"cannot write an animation as {path.name!r}: the file name must end in "
            f"{' or '.join(ANIMATION_SUFFIXES)}"
        )
    if not fps > 0:
        raise NinepoolError(f"fps must be > 0, got {fps}")
    _check_frames(frames)
    if suffix == ".gif":
        _write_gif(frames, path, fps)
    else:
        _write_mp4(frames, path, fps)
    return path


def _write_gif(frames, path: Path, fps: float):
    from PIL import Image  # heavy: loaded only to write a GIF

    # One palette for the whole animation, from a mosaic of a few frames.
    pick = np.unique(np.linspace(0, len(frames) - 1, min(len(frames), 8)).round().astype(int))
    mosaic = Image.fromarray(np.vstack([frames[j] for j in pick])[..., ::-1].copy())
    pal = mosaic.quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    imgs = [
        Image.fromarray(f[..., ::-1].copy()).quantize(palette=pal, dither=Image.Dither.NONE)
        for f in frames
    ]
    try:
        imgs[0].save(
            path,
            save_all=True,
            append_images=imgs[1:],
            duration=max(int(round(1000 / fps)), 10),
            loop=0,
        )
    except OSError as e:
        raise NinepoolError(f"could not write {str(path)!r}: {e}") from e


def _write_mp4(frames, path: Path, fps: float):
    h, w = frames[0].shape[:2]
    he, we = h + h % 2, w + w % 2  # mp4 encoders want even sizes
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (we, he))
    if not vw.isOpened():
        raise NinepoolError(f"could not open {str(path)!r} for writing (OpenCV mp4v)")
    try:
        for f in frames:
            if (he, we) != (h, w):
                f = cv2.copyMakeBorder(f, 0, he - h, 0, we - w, cv2.BORDER_CONSTANT)
            vw.write(np.ascontiguousarray(f))
    finally:
        vw.release()


def render_game(
    records,
    table: Table | None = None,
    path="game.gif",
    mode="fps",
    fps=20,
    hold: float = 0.5,
    **kw,
):
    """Replay ``records`` into ``path`` (.gif or .mp4); ``hold`` s of stills after each shot
    in fps mode. Returns the path."""
    suffix = Path(path).suffix.lower()
    if suffix not in ANIMATION_SUFFIXES:
        write_animation([], path, fps)  # raises the suffix error before any drawing
    frames = frames_for_records(records, table, mode=mode, fps=fps, hold=hold, **kw)
    return write_animation(frames, path, fps)


# ----- one picture of a game -------------------------------------------------------------------
def game_picture(records, table: Table | None = None, path_png=None, px_per_m: float = 300.0):
    """One picture of a game (like the paper's Fig. 5): the first shot's balls (faint), and for
    every shot its aiming line (dashed), the cue ball's path (one colour per shot) and a grey
    cue ball numbered with the shot at its starting point; the balls at the end (solid).
    Written to ``path_png`` if given; returns the Canvas."""
    table = table or make_table("9ft")
    if len(records) == 0:
        raise NinepoolError("no shots to draw")
    c = Canvas(table, px_per_m)
    first = records[0].before
    c.balls(np.asarray(first.balls), np.asarray(first.on_table, bool), alpha=0.3)
    r_px = max(int(round(DEFAULT.ball.R * px_per_m)), 3)
    starts = []
    for i, rec in enumerate(records):
        res, tr = _trace_of(rec, i)
        colour = SHOT_COLOURS[i % len(SHOT_COLOURS)]
        aim, _ = _aim_line(rec, table)
        if aim is not None:
            c.polyline(aim, colour, 1, dashed=True)
        t_end = float(tr.times[0, int(tr.length[0]) - 1])
        grid = np.union1d(np.arange(0.0, t_end, TRACE_STEP), tr.times[0, : tr.length[0]])
        xy, vis = ball_positions(tr, 0, grid, getattr(res, "params", None))
        c.polyline(xy[vis[:, 0], 0], colour, 2)
        starts.append(np.asarray(rec.before.balls[0], dtype=np.float64))
    last = records[-1].results
    c.balls(last.final_xy[0], last.on_table[0])
    for i, p in enumerate(starts):
        q = tuple(int(v) for v in c.px(p))
        cv2.circle(c.img, q, r_px, (150, 150, 150), -1, cv2.LINE_AA)
        cv2.circle(c.img, q, r_px, (20, 20, 20), 1, cv2.LINE_AA)
        txt = str(int(getattr(records[i].before, "shot_number", i)) + 1)
        fs = r_px / 22.0
        (tw, th), _ = cv2.getTextSize(txt, cv2.FONT_HERSHEY_SIMPLEX, fs, 1)
        org = (q[0] - tw // 2, q[1] + th // 2)
        cv2.putText(c.img, txt, org, cv2.FONT_HERSHEY_SIMPLEX, fs, (0, 0, 0), 1, cv2.LINE_AA)
    c.text(f"{len(records)} shots")
    if path_png is not None:
        c.save(path_png)
    return c
