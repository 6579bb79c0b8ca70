"""Top-down pictures of the table (OpenCV): balls, traces, aiming lines.

The long axis is drawn vertically with the foot rail (y = l) at the top, like the paper's Fig. 5.
"""

from __future__ import annotations

import cv2
import numpy as np

from ninepool_ti.errors import NinepoolError
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.table import BALL_IDS, Table, make_table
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
CLOTH = (95, 120, 20)
RAIL = (30, 60, 110)
CUSHION = (60, 95, 15)


class Canvas:
    """A picture of a table with a metres-to-pixels map."""

    def __init__(self, table: Table | None = None, px_per_m: float = 300.0, margin: float = 0.1):
        self.table = table or make_table("9ft")
        self.s = px_per_m
        self.m = margin
        t = self.table
        self.width = int(round((t.w + 2 * margin) * px_per_m))
        self.height = int(round((t.l + 2 * margin) * px_per_m))
        self.img = np.zeros((self.height, self.width, 3), np.uint8)
        self._draw_table()

    def px(self, xy) -> np.ndarray:
        """Pixel coordinates (int) of table points xy [..., 2]."""
        xy = np.asarray(xy, dtype=np.float64)
        u = (xy[..., 0] + self.m) * self.s
        v = (self.table.l + self.m - xy[..., 1]) * self.s
        return np.stack([u, v], -1).round().astype(np.int32)

    def _draw_table(self):
        t, img = self.table, self.img
        img[:] = RAIL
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

    def balls(self, xy, on_table=None, R: float = DEFAULT.ball.R, alpha: float = 1.0):
        """Draw numbered balls at xy [10, 2] (only those on the table)."""
        on_table = np.ones(10, bool) if on_table is None else np.asarray(on_table)
        layer = self.img.copy()
        r = max(int(round(R * self.s)), 3)
        for b in range(10):
            if not on_table[b]:
                continue
            c = tuple(int(v) for v in self.px(xy[b]))
            cv2.circle(layer, c, r, BALL_COLOURS[b], -1, cv2.LINE_AA)
            if b == 9:
                cv2.circle(layer, c, max(r * 6 // 10, 2), (245, 245, 245), -1, cv2.LINE_AA)
            cv2.circle(layer, c, r, (10, 10, 10), 1, cv2.LINE_AA)
            if b > 0:
                txt = BALL_IDS[b]
                fs = r / 22.0
                (tw, th), _ = cv2.getTextSize(txt, cv2.FONT_HERSHEY_SIMPLEX, fs, 1)
                fg = (255, 255, 255) if b in (2, 3, 4, 7, 8) else (0, 0, 0)
                org = (c[0] - tw // 2, c[1] + th // 2)
                cv2.putText(layer, txt, org, cv2.FONT_HERSHEY_SIMPLEX, fs, fg, 1, cv2.LINE_AA)
        cv2.addWeighted(layer, alpha, self.img, 1 - alpha, 0, dst=self.img)
        return self

    def polyline(self, pts, colour=(255, 255, 255), thickness=1, dashed=False):
        pts = np.asarray(pts, dtype=np.float64)
        if len(pts) < 2:
            return self
        p = self.px(pts)
        if not dashed:
            cv2.polylines(self.img, [p.reshape(-1, 1, 2)], False, colour, thickness, cv2.LINE_AA)
            return self
        for a, b in zip(p[:-1], p[1:]):
            seg = np.linspace(a, b, max(int(np.hypot(*(b - a)) / 6), 2))
            for k in range(0, len(seg) - 1, 2):
                q0, q1 = seg[k].astype(int), seg[k + 1].astype(int)
                cv2.line(self.img, tuple(q0), tuple(q1), colour, thickness, cv2.LINE_AA)
        return self

    def text(self, s: str, row: int = 0, colour=(255, 255, 255)):
        y = 16 + 16 * row
        cv2.putText(self.img, s, (6, y), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(self.img, s, (6, y), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
        return self

    def save(self, path: str):
        if not cv2.imwrite(str(path), self.img):
            raise NinepoolError(f"could not write image {path!r}")
        return path


def shot_picture(balls, on_table, results, n: int = 0, title: str = "", px_per_m=300.0):
    """Start positions (faint), the traced paths and the final positions of shot n."""
    c = Canvas(results.table, px_per_m)
    c.balls(balls[n], on_table[n], alpha=0.35)
    if results.trace is not None:
        for b, p in enumerate(paths(results.trace, n, results.params)):
            colour = BALL_COLOURS[b] if b != 8 else (90, 90, 90)
            c.polyline(p, colour, 2 if b == 0 else 1)
    c.balls(results.final_xy[n], results.on_table[n])
    if title:
        c.text(title)
    return c
