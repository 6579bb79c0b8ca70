"""Shot pictures (ninepool_ti.io.render): words above the table, never on it, and balls whose
numbers can be read."""

import cv2
import numpy as np
from helpers import shot_arrays

from ninepool_ti.io import render
from ninepool_ti.physics.shots import simulate_shots
from ninepool_ti.physics.table import make_table

TABLE = make_table("9ft")
START = {"cue": (0.81, 0.93), "1": (0.96, 1.47), "5": (0.3, 2.0)}


def shot():
    balls, on, acts = shot_arrays(START, (1.5, 75.0, 0.0, 0.0, 0.0))
    return balls, on, simulate_shots(balls, on, acts, trace=True)


def assert_picture(img, shape):
    """The picture has the expected size and is not blank: many colours, much of it drawn."""
    assert img.shape == shape
    assert img.reshape(-1, 3).std(0).max() > 20
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50


def test_shot_picture_has_its_title_and_legend_above_the_table(tmp_path):
    balls, on, res = shot()
    title = "s1: V0=1.50 phi=75.0 theta=0 a=0.00 b=0.00"
    c = render.shot_picture(balls, on, res, 0, title)
    path = c.save(tmp_path / "shot.png")
    img = cv2.imread(str(path))
    assert_picture(img, (c.height, c.width, 3))
    # The header (title, legend) ends above the rail: no text runs over a pocket.
    top_pocket = c.px(TABLE.pockets[4, :2])
    assert c.header == 2 * render.HEADER_ROW + 6
    assert top_pocket[1] - TABLE.pockets[4, 2] * c.s > c.header
    assert (img[: c.header - 1, -3:] == render.HEADER_BG).all()
    # The title's ink stays inside the title's own box (no ghost glyph after it).
    row0 = img[: render.HEADER_ROW] != render.HEADER_BG
    ink_cols = np.nonzero(row0.any(axis=(0, 2)))[0]
    (tw, _), _ = cv2.getTextSize(title, render.FONT, render.HEADER_SCALE, 1)
    assert ink_cols.min() >= 4 and ink_cols.max() <= 6 + tw + 1
    # The start positions are drawn faint, the rest positions solid.
    # (Beside the centre: the cue ball's path runs from it along phi = 75 deg.)
    side = np.round(0.6 * c.r_px * np.array([np.sin(np.radians(75)), np.cos(np.radians(75))]))
    u, v = (c.px(balls[0, 0]) + side).astype(int)
    solid = np.array(render.BALL_COLOURS[0])
    faint = img[v, u].astype(int)
    assert np.abs(faint - solid).max() > 40  # the cue ball's start is not a solid ball
    assert np.abs(faint - np.array(render.CLOTH)).max() > 40  # but it is drawn
    rest = c.px(res.final_xy[0, 0])
    assert np.abs(img[rest[1], rest[0]].astype(int) - solid).max() <= 25


def test_ball_numbers_are_sized_to_the_ball():
    """At the replay scale a number is about 1.15 r tall: readable, inside its ball."""
    for r in (6, 9, 14):
        img = np.zeros((4 * r, 4 * r, 3), np.uint8)
        render.draw_ball(img, (2 * r, 2 * r), r, 4)
        ink = (np.abs(img.astype(int) - np.array(render.BALL_COLOURS[4])).max(-1) > 100) & (
            img.max(-1) > 200
        )
        rows = np.nonzero(ink.any(1))[0]
        height = rows.max() - rows.min() + 1
        assert 0.9 * r <= height <= 1.4 * r
        assert rows.min() > r and rows.max() < 3 * r  # inside the disc


def test_pocket_words_follow_the_picture():
    """The foot rail is drawn at the top, x = 0 at the left: lt is the top-left corner."""
    c = render.Canvas(TABLE, 100)
    for pid, words in render.POCKET_WORDS.items():
        x, y, _ = TABLE.pockets[render.POCKET_IDS.index(pid)]
        u, v = c.px([x, y])
        side = "left" if u < c.width / 2 else "right"
        end = "top" if v < c.height / 3 else "bottom" if v > 2 * c.height / 3 else "side"
        assert side in words and (end in words)
