"""Replays: a game (or one shot) as an animation, and a whole game in one picture (Fig. 5).

``frames_for_records`` turns a list of ``game.ShotRecord`` (played with ``trace=True``) into
BGR frames; ``write_animation`` writes them as a GIF (Pillow) or an MP4 (H.264 through PyAV,
which browsers play).

Frames. Each frame is a ``render.Canvas`` of the table (foot rail at the top) under a header of
``HEADER_ROWS`` rows that tells the game as it unfolds, never ahead of it:
  row 0  which shot and who plays it: "shot 3: mcts, ball on 4" ("break" for the break);
  row 1  what the shot aims at, known before it is played: "aims: the 4 into the top-right
         pocket" (the macro; otherwise the cue direction and speed);
  row 2  while the balls roll, the time and each ball that has dropped so far ("4 in
         top-right pocket"); once they are at rest, the referee's call ("legal: 4 in
         top-right pocket; mcts shoots again", "foul: scratch ...", "9 in left side pocket:
         mcts wins");
  row 3  the object balls 1-9, bright while on the table, faint from the moment they drop.
On the table: the shot's aiming line (the macro's path, dashed white, when the record has one;
otherwise the cue direction phi, dashed grey, up to the cushions), the cue ball's trace so far
(solid light blue) and the balls at that moment. A ball disappears once it drops.

Timing. mode "event": one frame per traced event of each shot (the state right after it; the
first is the cue strike at t = 0), nothing else, so a shot gives ``trace.length`` frames.
mode "fps": frames every 1/fps s of simulated time from t = 0 to the shot's last event
(the one nearest the end is moved onto it, so each shot ends at rest): round(T fps) + 1 frames
for a shot of T seconds. Between events k and k+1 a ball follows the analytic law from
``states[k]`` (``trajectory.position_at``). ``hold`` adds that many seconds of still frames
after each shot (fps mode only), showing the call. When the total exceeds ``max_frames`` an
evenly spaced subset is kept (the first and last frames included).

Shot numbers count the shots after the break, as ``ninepool play`` does ("ran out in 6
shots": break, shot 1 ... shot 6). ``names`` gives a name per shooter index (the run-out
protocol has one player: ``ninepool play`` passes the agent's name); without it shooters are
"player 1" and "player 2".
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import cv2
import numpy as np

from ninepool_ti.errors import NinepoolError
from ninepool_ti.game.rules import ball_on
from ninepool_ti.io.render import (
    POCKET_WORDS,
    START_ALPHA,
    Canvas,
    canvas_width,
    draw_ball,
    outlined_text,
    put_text,
    text_room,
    wrap_to_fit,
)
from ninepool_ti.physics.kernels import layout as L
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.table import POCKET_IDS, Table, make_table
from ninepool_ti.physics.trajectory import position_at

HEADER_ROWS = 4  # header rows above the table in every replay frame
FRAME_PX_PER_M = 320  # replay scale: balls 9 px in radius, numbers about 10 px tall
ANIMATION_SUFFIXES = (".gif", ".mp4")
MODES = ("event", "fps")
AIM_MACRO = (255, 255, 255)
AIM_PHI = (170, 170, 170)
TRACE = (230, 190, 110)  # the cue ball's trace in replay frames (light blue)
TRACE_STEP = 0.01  # s between samples of the cue-ball trace
GOOD, BAD, WIN, PLAIN = (120, 230, 120), (110, 110, 255), (0, 215, 255), (255, 255, 255)
RACK_R = 8  # px radius of the balls in the header's row of balls on the table
MP4_CODEC = "h264"  # libx264 in PyAV's wheels; yuv420p plays in every browser
MP4_CRF = 20  # constant quality (lower is better; 23 is x264's default)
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
FOUL_WORDS = {
    "no_contact": "the cue ball hit no ball",
    "wrong_ball_first": "another ball hit first",
    "no_rail": "no rail after contact",
    "scratch": "scratch (cue ball pocketed)",
    "illegal_break": "illegal break",
}
KIND_WORDS = {
    "direct": "the {on} into the {pocket} pocket",
    "bank": "bank the {on} into the {pocket} pocket",
    "kick": "kick off a rail to the {on}, into the {pocket} pocket",
    "combo": "the {on} sends the {via} into the {pocket} pocket",
    "sweep": "the {on} into the {pocket} pocket (aim found by simulation)",
    "safe": "a safe hit on the {on}",
}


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


# ----- words ----------------------------------------------------------------------------------
def shot_labels(records) -> list:
    """ "break" for a break, else "shot k" with k counting the shots after the break."""
    out, k = [], 0
    for rec in records:
        if getattr(rec.before, "is_break", False):
            out.append("break")
        else:
            k += 1
            out.append(f"shot {k}")
    return out


def player_name(rec, names=None) -> str:
    who = int(getattr(rec.before, "shooter", 0))
    if names and 0 <= who < len(names):
        return str(names[who])
    return f"player {who + 1}"


def pocket_words(ball: int, pocket: int) -> str:
    """ "4 in top-right pocket", "cue ball in left side pocket" (as seen in the pictures)."""
    what = "cue ball" if ball == 0 else str(ball)
    return f"{what} in {POCKET_WORDS[POCKET_IDS[pocket]]} pocket"


def plan_words(rec) -> str:
    """What a shot aims at, known before it is played."""
    macro = getattr(rec, "macro", None)
    action = getattr(rec, "action", None)
    if getattr(rec.before, "is_break", False) and action is not None:
        return f"breaks at {float(action[0]):.1f} m/s"
    if macro is not None and macro.kind in KIND_WORDS:
        pocket = POCKET_WORDS[POCKET_IDS[macro.pocket]] if macro.pocket >= 0 else "-"
        words = KIND_WORDS[macro.kind].format(on=macro.target, via=macro.via, pocket=pocket)
        return f"aims: {words}"
    if action is not None:
        a = np.asarray(action, dtype=float)
        return f"aims: phi {a[1]:.1f} deg at {a[0]:.1f} m/s"
    return ""


def call_words(rec, names=None):
    """(words, colour) of the referee's call on a shot whose balls are at rest."""
    res = getattr(rec, "results", None)
    pots = []
    if res is not None and hasattr(res, "pocketed"):
        pots = [pocket_words(b, p) for b, p, _ in res.pocketed(0)]
    dropped = ", ".join(pots) if pots else "nothing pocketed"
    v = getattr(rec, "verdict", None)
    if v is None:
        return dropped, PLAIN
    who = player_name(rec, names)
    if v.game_over:
        if v.winner == "shooter":
            return f"{dropped}: {who} wins", WIN
        why = f"foul: {FOUL_WORDS.get(v.foul, v.foul)}" if v.foul else dropped
        return f"{why}: {who} loses", BAD
    if v.foul:
        return f"foul: {FOUL_WORDS.get(v.foul, v.foul)}; {dropped}", BAD
    if getattr(rec.before, "is_break", False):
        return f"{dropped}", PLAIN
    if v.continues:
        return f"legal: {dropped}; {who} shoots again", GOOD
    return f"no pot: {dropped}; turn over", BAD


def header_lines(rec, label: str, t: float, at_rest: bool, names=None) -> list:
    """The header's first three rows for record ``rec`` at time ``t`` of its shot:
    [(words, colour)] (see the module docstring)."""
    before = rec.before
    if label == "break":
        head = "break"
    else:
        on = int(ball_on(before.on_table))
        head = f"{label}: {player_name(rec, names)}" + (f", ball on {on}" if on > 0 else "")
    if at_rest:
        status = call_words(rec, names)
    else:
        res = getattr(rec, "results", None)
        so_far = []
        if res is not None and hasattr(res, "pocketed"):
            so_far = [pocket_words(b, p) for b, p, tp in res.pocketed(0) if tp <= t]
        status = (f"t = {t:.2f} s" + ("   " + ", ".join(so_far) if so_far else ""), PLAIN)
    return [(head, PLAIN), (plan_words(rec), (200, 200, 200)), status]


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


def frame_canvas(table: Table | None = None, px_per_m: float = FRAME_PX_PER_M) -> Canvas:
    """The empty replay frame: the table under ``HEADER_ROWS`` rows of header."""
    return Canvas(table or make_table("9ft"), px_per_m, header_rows=HEADER_ROWS)


def frame_pixel(xy, table: Table | None = None, px_per_m: float = FRAME_PX_PER_M) -> np.ndarray:
    """Pixel (column, row) in a replay frame of table points xy [..., 2]."""
    return frame_canvas(table, px_per_m).px(xy)


def _draw_header(c: Canvas, lines, up: np.ndarray):
    """Header rows 0-2 from ``lines``; row 3: object balls 1-9, bright where ``up`` (on the
    table at that moment), faint once pocketed."""
    for row, (s, colour) in enumerate(lines):
        c.text(s, row, colour)
    y = 16 + 22 * 3 - 4
    put_text(c.img, "on the table:", (6, y + 4), 0.42, (200, 200, 200))
    head = c.img[: c.header]
    faint = head.copy()
    for b in range(1, 10):
        x = 112 + (b - 1) * (2 * RACK_R + 4)
        draw_ball(head if up[b] else faint, (x, y), RACK_R, b)
        if up[b]:  # a light ring, so the 8 shows on the dark header
            cv2.circle(head, (x, y), RACK_R + 1, (150, 150, 150), 1, cv2.LINE_AA)
    cv2.addWeighted(faint, 0.3, head, 0.7, 0, dst=faint)
    down = np.zeros(head.shape[:2], bool)
    for b in range(1, 10):
        if not up[b]:
            x = 112 + (b - 1) * (2 * RACK_R + 4)
            down[y - RACK_R - 1 : y + RACK_R + 2, x - RACK_R - 1 : x + RACK_R + 2] = True
    head[down] = faint[down]


def frames_for_records(
    records,
    table: Table | None = None,
    mode: str = "event",
    fps: float = 30,
    px_per_m: float = FRAME_PX_PER_M,
    max_frames: int = 3000,
    hold: float = 0.0,
    names=None,
) -> list:
    """BGR uint8 frames [h, w, 3] replaying ``records`` (see the module docstring)."""
    table = table or make_table("9ft")
    if mode not in MODES:
        raise NinepoolError(f"unknown replay mode {mode!r}; choose one of {list(MODES)}")
    if not fps > 0:
        raise NinepoolError(f"fps must be > 0, got {fps}")
    if int(max_frames) < 1:
        raise NinepoolError(f"max_frames must be >= 1, got {max_frames}")
    # Frame plan: (record, time, event index or None, at rest) tuples.
    plan = []
    for i, rec in enumerate(records):
        res, tr = _trace_of(rec, i)
        k_len = int(tr.length[0])
        if k_len < 1:
            raise NinepoolError(f"record {i} has an empty trace")
        t_end = float(tr.times[0, k_len - 1])
        if mode == "event":
            plan += [(i, float(tr.times[0, k]), k, k == k_len - 1) for k in range(k_len)]
        else:
            ts = _frame_times(t_end, fps)
            ts = np.concatenate([ts, np.full(int(round(hold * fps)), t_end)])
            plan += [(i, float(t), None, t >= t_end) for t in ts]
    if not plan:
        return []
    if len(plan) > max_frames:
        keep = np.unique(np.linspace(0, len(plan) - 1, int(max_frames)).round().astype(int))
        plan = [plan[j] for j in keep]
    labels = shot_labels(records)
    base = frame_canvas(table, px_per_m)
    table_img = base.img.copy()
    frames = []
    cache = {}
    for i, t, k, at_rest in plan:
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
        was_on = np.asarray(rec.before.on_table, bool)
        vis = vis & was_on
        base.img = table_img.copy()
        if aim is not None:
            base.polyline(aim, aim_col, 1, dashed=True)
        past = (grid < t) & cue_vis
        pts = cue_xy[past]
        if vis[0]:
            pts = np.concatenate([pts, xy[:1]])
        base.polyline(pts, TRACE, 2)
        base.balls(xy, vis)
        _draw_header(base, header_lines(rec, labels[i], t, at_rest, names), vis)
        frames.append(base.img)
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
    (H.264, yuv420p, through PyAV; an odd width or height gets one black row or column).
    Returns the path."""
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
    import av  # heavy (FFmpeg): loaded only to write an MP4

    h, w = frames[0].shape[:2]
    he, we = h + h % 2, w + w % 2  # yuv420p needs even sizes
    try:
        out = av.open(str(path), mode="w", options={"movflags": "+faststart"})
    except (OSError, av.error.FFmpegError) as e:
        raise NinepoolError(f"could not open {str(path)!r} for writing: {e}") from e
    try:
        stream = out.add_stream(MP4_CODEC, rate=Fraction(fps).limit_denominator(1001))
        stream.width, stream.height = we, he
        stream.pix_fmt = "yuv420p"
        stream.options = {"crf": str(MP4_CRF)}
        for f in frames:
            if (he, we) != (h, w):
                f = cv2.copyMakeBorder(f, 0, he - h, 0, we - w, cv2.BORDER_CONSTANT)
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(f), format="bgr24")
            out.mux(stream.encode(frame))
        out.mux(stream.encode())  # flush the encoder
    except (OSError, av.error.FFmpegError) as e:
        raise NinepoolError(f"could not write {str(path)!r}: {e}") from e
    finally:
        out.close()


def render_game(
    records,
    table: Table | None = None,
    path="game.gif",
    mode="fps",
    fps=20,
    hold: float = 1.0,
    **kw,
):
    """Replay ``records`` into ``path`` (.gif or .mp4); ``hold`` s of stills after each shot
    in fps mode (they show the referee's call). Keywords go to ``frames_for_records``
    (``names``, ``px_per_m``, ``max_frames``). Returns the path."""
    suffix = Path(path).suffix.lower()
    if suffix not in ANIMATION_SUFFIXES:
        write_animation([], path, fps)  # raises the suffix error before any drawing
    frames = frames_for_records(records, table, mode=mode, fps=fps, hold=hold, **kw)
    return write_animation(frames, path, fps)


# ----- one picture of a game -------------------------------------------------------------------
GAME_LEGEND_1 = (
    ("ball", START_ALPHA, "balls at the start"),
    ("ball", 1.0, "balls at the end"),
)
GAME_LEGEND_2 = (
    ("ring", (200, 200, 200), "cue ball before shot k"),
    ("line", (200, 200, 200), "its path"),
    ("dashed", (200, 200, 200), "aim"),
)


def game_summary(records, names=None) -> list:
    """The game picture's two title rows, [(words, colour)]: the shots counted as
    ``ninepool play`` counts them ("break + 6 shots by mcts") and the last call."""
    labels = shot_labels(records)
    n_shots = sum(1 for s in labels if s != "break")
    count = ("break + " if "break" in labels else "") + f"{n_shots} shot"
    count += "" if n_shots == 1 else "s"
    if names:
        count += f" by {player_name(records[-1], names)}"
    end, colour = call_words(records[-1], names)
    return [(count, PLAIN), (f"last: {end}", colour)]


def game_picture(
    records,
    table: Table | None = None,
    path_png=None,
    px_per_m: float = 300.0,
    names=None,
):
    """One picture of a game (like the paper's Fig. 5): the balls at the start (faint) and at
    the end (solid); for every shot, in one colour per shot, a ring where the cue ball stood
    with the shot's number beside it ("B" for the break), the cue ball's path (solid) and the
    aiming line (dashed). The header counts the shots as ``ninepool play`` does, names the
    final call and has a legend. Written to ``path_png`` if given; returns the Canvas."""
    table = table or make_table("9ft")
    if len(records) == 0:
        raise NinepoolError("no shots to draw")
    # The call can name many pockets: it takes as many header rows as it needs to be read.
    (count, plain), (call, colour) = game_summary(records, names)
    room = text_room(canvas_width(table, px_per_m))
    rows = [(count, plain)] + [(line, colour) for line in wrap_to_fit(call, room)]
    c = Canvas(table, px_per_m, header_rows=len(rows) + 2)
    first = records[0].before
    c.balls(np.asarray(first.balls), np.asarray(first.on_table, bool), alpha=START_ALPHA)
    labels = shot_labels(records)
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
    last = records[-1].results
    c.balls(last.final_xy[0], last.on_table[0])
    # Start rings last, so no path hides them; the number sits up and right of the ring.
    for i, rec in enumerate(records):
        colour = SHOT_COLOURS[i % len(SHOT_COLOURS)]
        q = c.px(np.asarray(rec.before.balls[0], dtype=np.float64))
        cv2.circle(c.img, tuple(int(v) for v in q), c.r_px + 1, (0, 0, 0), 4, cv2.LINE_AA)
        cv2.circle(c.img, tuple(int(v) for v in q), c.r_px + 1, colour, 2, cv2.LINE_AA)
        txt = "B" if labels[i] == "break" else labels[i].split()[1]
        outlined_text(c.img, txt, (q[0] + c.r_px + 2, q[1] - c.r_px + 2), 0.5, colour)
    for row, (words, colour) in enumerate(rows):
        c.text(words, row, colour)
    c.legend(GAME_LEGEND_1, row=len(rows))
    c.legend(GAME_LEGEND_2, row=len(rows) + 1)
    if path_png is not None:
        c.save(path_png)
    return c
