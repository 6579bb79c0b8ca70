"""Top-down pictures of the table (OpenCV): balls, traces, aiming lines, a header with words.

The long axis is drawn vertically with the foot rail (y = l) at the top, like the paper's Fig. 5,
so pocket ``lt`` is the top-left corner of the picture. Text never lies on the table: a
``Canvas`` with ``header_rows`` > 0 has a dark strip above the rail for titles and legends, and
``px`` maps table points below it.
"""

from __future__ import annotations

import os

import cv2
import numpy as np

from ninepool_ti.errors import NinepoolError
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.table import BALL_IDS, POCKET_IDS, Table, make_table
from ninepool_ti.physics.trajectory import paths

# BGR colours of a standard set (1 yellow ... 8 black, 9 yellow stripe).
BALL_COLOURS = {
    0: (235, 235, 235),
    1: (0, 215, 255),
    2: (200, 80, 20),
    3: (40, 40, 220),
    4: (140, 40, 120),
    5: (0, 130, 255),
    6: (60, 140, 30),
    7: (40, 30, 120),
    8: (20, 20, 20),
    9: (0, 215, 255),
}
DARK_NUMBER = (2, 3, 4, 6, 7, 8)  # balls whose number is written in white
CLOTH = (95, 120, 20)
RAIL = (30, 60, 110)
CUSHION = (60, 95, 15)
HEADER_BG = (32, 32, 32)
FONT = cv2.FONT_HERSHEY_SIMPLEX
INK_PER_SCALE = 21.0  # ink height in pixels of a digit drawn at font scale 1 (measured)
HEADER_ROW = 22  # pixels per header row
HEADER_SCALE = 0.5  # font scale of header text (digits ~10 px tall)
START_ALPHA = 0.35  # opacity of the balls drawn where a shot started

# Pockets in the words of someone looking at the picture (foot rail at the top).
POCKET_WORDS = dict(
    zip(
        POCKET_IDS,
        ("bottom-left", "bottom-right", "left side", "right side", "top-left", "top-right"),
    )
)


def ball_radius_px(px_per_m: float) -> int:
    """Radius in pixels of a drawn ball (never under 3 px, so a ball stays a disc)."""
    return max(int(round(DEFAULT.ball.R * px_per_m)), 3)


def put_text(img, s: str, org, scale: float, colour, thickness: int = 1):
    """Antialiased text with its baseline at ``org`` (column, row)."""
    org = (int(org[0]), int(org[1]))
    cv2.putText(img, s, org, FONT, scale, colour, thickness, cv2.LINE_AA)


def outlined_text(img, s: str, org, scale: float, colour):
    """Text with a one-pixel dark outline (the same glyphs shifted, so it stays aligned)."""
    x, y = int(org[0]), int(org[1])
    for dx, dy in ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (1, 1), (-1, 1), (1, -1)):
        put_text(img, s, (x + dx, y + dy), scale, (0, 0, 0))
    put_text(img, s, (x, y), scale, colour)


def fit_scale(s: str, width: int, scale: float = HEADER_SCALE, smallest: float = 0.3) -> float:
    """The largest font scale <= ``scale`` at which ``s`` fits in ``width`` pixels."""
    w = cv2.getTextSize(s, FONT, scale, 1)[0][0]
    return scale if w <= width else max(smallest, scale * width / max(w, 1))


def wrap_to_fit(s: str, width: int, smallest: float = 0.4, seps=("; ", ", ")) -> list:
    """``s`` as header lines that each fit ``width`` pixels at a font scale of at least
    ``smallest``: one line where it fits, else broken after its ``seps`` (the first that
    helps), each piece kept whole; a piece longer than a line is left to shrink."""

    def fits(t):
        return fit_scale(t, width, smallest=0.0) >= smallest

    if fits(s):
        return [s]
    for sep in seps:
        pieces = s.split(sep)
        if len(pieces) < 2:
            continue
        lines = [pieces[0]]
        for piece in pieces[1:]:
            joined = lines[-1] + sep + piece
            if fits(joined):
                lines[-1] = joined
            else:
                lines[-1] += sep.rstrip()
                lines.append(piece)
        if len(lines) > 1:
            return [ln for line in lines for ln in wrap_to_fit(line, width, smallest, seps[1:])]
    return [s]


def draw_ball(img, centre, r: int, b: int, thickness_px: int = 1):
    """Ball ``b`` (0 = cue) as a disc of radius ``r`` px with its number in a contrasting
    colour, about 1.15 r tall (so a number is readable once r is 8 px or more)."""
    c = (int(centre[0]), int(centre[1]))
    cv2.circle(img, c, r, BALL_COLOURS[b], -1, cv2.LINE_AA)
    if b == 9:  # the stripe ball: a white band behind the number
        cv2.circle(img, c, max(r * 7 // 10, 2), (245, 245, 245), -1, cv2.LINE_AA)
    cv2.circle(img, c, r, (10, 10, 10), thickness_px, cv2.LINE_AA)
    if b == 0:
        return
    txt = BALL_IDS[b]
    fs = 1.15 * r / INK_PER_SCALE
    th = 2 if r >= 9 else 1
    tw = cv2.getTextSize(txt, FONT, fs, th)[0][0]
    fg = (255, 255, 255) if b in DARK_NUMBER else (0, 0, 0)
    put_text(img, txt, (c[0] - tw // 2, c[1] + int(round(0.575 * r))), fs, fg, th)


def canvas_width(table: Table, px_per_m: float, margin: float = 0.1) -> int:
    """Pixel width of a ``Canvas`` of ``table`` (the table plus ``margin`` m each side)."""
    return int(round((table.w + 2 * margin) * px_per_m))


def text_room(width: int, x: int = 6, right: int = 0) -> int:
    """Pixels a header line starting at column ``x`` has on a picture ``width`` wide, less
    ``right`` (what ``Canvas.text`` fits its words into)."""
    return width - x - 6 - right


class Canvas:
    """A picture of a table with a metres-to-pixels map, under ``header_rows`` rows of header
    (``HEADER_ROW`` px each, plus a few pixels of padding when there are any)."""

    def __init__(
        self,
        table: Table | None = None,
        px_per_m: float = 300.0,
        margin: float = 0.1,
        header_rows: int = 0,
    ):
        self.table = table or make_table("9ft")
        self.s = px_per_m
        self.m = margin
        self.header = HEADER_ROW * header_rows + (6 if header_rows else 0)
        t = self.table
        self.width = canvas_width(t, px_per_m, margin)
        self.height = int(round((t.l + 2 * margin) * px_per_m)) + self.header
        self.img = np.zeros((self.height, self.width, 3), np.uint8)
        self.r_px = ball_radius_px(px_per_m)
        self._draw_table()

    def px(self, xy) -> np.ndarray:
        """Pixel coordinates (column, row; int) of table points xy [..., 2]."""
        xy = np.asarray(xy, dtype=np.float64)
        u = (xy[..., 0] + self.m) * self.s
        v = (self.table.l + self.m - xy[..., 1]) * self.s + self.header
        return np.stack([u, v], -1).round().astype(np.int32)

    def _draw_table(self):
        t, img = self.table, self.img
        img[:] = RAIL
        img[: self.header] = HEADER_BG
        cw = t.cushion_width
        cv2.rectangle(
            img, tuple(self.px([-cw, t.l + cw])), tuple(self.px([t.w + cw, -cw])), CUSHION, -1
        )
        cv2.rectangle(img, tuple(self.px([0, t.l])), tuple(self.px([t.w, 0])), CLOTH, -1)
        for x, y, r in t.pockets:
            cv2.circle(img, tuple(self.px([x, y])), int(r * self.s), (15, 15, 15), -1, cv2.LINE_AA)
        for x, y, r in t.jaws:
            cv2.circle(
                img, tuple(self.px([x, y])), max(int(r * self.s), 1), CUSHION, -1, cv2.LINE_AA
            )
        for seg in t.linear:
            cv2.line(
                img,
                tuple(self.px(seg[:2])),
                tuple(self.px(seg[2:])),
                (140, 190, 60),
                1,
                cv2.LINE_AA,
            )
        # Head string and foot spot.
        y = t.head_string
        cv2.line(
            img, tuple(self.px([0, y])), tuple(self.px([t.w, y])), (120, 150, 60), 1, cv2.LINE_AA
        )
        cv2.circle(img, tuple(self.px(t.foot_spot)), 2, (200, 220, 200), -1)
        if self.header:
            img[: self.header] = HEADER_BG  # the rail's top edge stops at the header

    def balls(self, xy, on_table=None, R: float = DEFAULT.ball.R, alpha: float = 1.0):
        """Draw numbered balls at xy [10, 2] (only those on the table); ``alpha`` < 1 draws
        them faint (where a shot started)."""
        on_table = np.ones(10, bool) if on_table is None else np.asarray(on_table)
        layer = self.img.copy()
        r = max(int(round(R * self.s)), 3)
        for b in range(10):
            if on_table[b]:
                draw_ball(layer, self.px(xy[b]), r, b)
        cv2.addWeighted(layer, alpha, self.img, 1 - alpha, 0, dst=self.img)
        return self

    def polyline(self, pts, colour=(255, 255, 255), thickness=1, dashed=False):
        pts = np.asarray(pts, dtype=np.float64)
        if len(pts) < 2:
            return self
        draw_polyline(self.img, self.px(pts), colour, thickness, dashed)
        return self

    def text(self, s: str, row: int = 0, colour=(255, 255, 255), x: int = 6, right: int = 0):
        """Write ``s`` in header row ``row`` from column ``x`` (shrunk to fit the width less
        ``right`` pixels); without a header, on the picture with an outline."""
        fs = fit_scale(s, text_room(self.width, x, right))
        y = 16 + HEADER_ROW * row
        if self.header:
            put_text(self.img, s, (x, y), fs, colour)
        else:
            outlined_text(self.img, s, (x, y), fs, colour)
        return self

    def legend(self, items, row: int, x: int = 6):
        """A legend in header row ``row``: ``items`` are (kind, colour, words) with kind one
        of "ball" (a faint or solid ball: colour is the alpha), "ring", "line", "dashed".
        Returns the column where it ends."""
        y = 16 + HEADER_ROW * row
        mid = y - 4
        for kind, colour, words in items:
            if kind == "ball":
                layer = self.img.copy()
                draw_ball(layer, (x + 7, mid), 7, 0)
                cv2.addWeighted(layer, colour, self.img, 1 - colour, 0, dst=self.img)
                x += 18
            elif kind == "ring":
                cv2.circle(self.img, (x + 7, mid), 6, colour, 2, cv2.LINE_AA)
                x += 18
            else:
                pts = np.array([[x, mid], [x + 22, mid]])
                draw_polyline(self.img, pts, colour, 2, kind == "dashed", dash=4)
                x += 27
            put_text(self.img, words, (x, y), 0.42, (230, 230, 230))
            x += cv2.getTextSize(words, FONT, 0.42, 1)[0][0] + 12
        return x

    def save(self, path: str):
        # Encoded here and written by Python, so that a full disk is an OSError that names
        # its cause (cv2.imwrite only returns False, after libpng prints to stderr).
        ok, data = cv2.imencode(os.path.splitext(str(path))[1] or ".png", self.img)
        if not ok:
            raise NinepoolError(f"could not encode image {path!r}")
        with open(path, "wb") as f:
            f.write(data.tobytes())
        return path


def draw_polyline(img, p, colour, thickness=1, dashed=False, dash: int = 6):
    """Pixel polyline p [K, 2]; dashed: ``dash`` px on, ``dash`` px off."""
    p = np.asarray(p, dtype=np.int32)
    if not dashed:
        cv2.polylines(img, [p.reshape(-1, 1, 2)], False, colour, thickness, cv2.LINE_AA)
        return
    for a, b in zip(p[:-1], p[1:]):
        seg = np.linspace(a, b, max(int(np.hypot(*(b - a)) / dash), 2))
        for k in range(0, len(seg) - 1, 2):
            q0, q1 = seg[k].astype(int), seg[k + 1].astype(int)
            cv2.line(img, tuple(q0), tuple(q1), colour, thickness, cv2.LINE_AA)


SHOT_LEGEND = (
    ("ball", START_ALPHA, "start"),
    ("ball", 1.0, "at rest"),
    ("line", BALL_COLOURS[0], "paths"),
)


def shot_picture(balls, on_table, results, n: int = 0, title: str = "", px_per_m=300.0):
    """Shot n in one picture: the balls where they started (faint), their traced paths (in
    each ball's colour, the 8's grey) and where they came to rest (solid), under a header
    with ``title`` and a legend that says which is which."""
    c = Canvas(results.table, px_per_m, header_rows=2)
    c.balls(balls[n], on_table[n], alpha=START_ALPHA)
    if results.trace is not None:
        for b, p in enumerate(paths(results.trace, n, results.params)):
            colour = BALL_COLOURS[b] if b != 8 else (90, 90, 90)
            c.polyline(p, colour, 2 if b == 0 else 1)
    c.balls(results.final_xy[n], results.on_table[n])
    if title:
        c.text(title)
    c.legend(SHOT_LEGEND, row=1)
    return c
