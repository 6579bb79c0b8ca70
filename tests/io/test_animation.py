"""Replays of a game (ninepool_ti.io.animation) on a tiny two-shot game."""

from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from PIL import Image

from ninepool_ti.errors import NinepoolError
from ninepool_ti.game.omega import macros, natural_speed
from ninepool_ti.game.state import new_game, place_cue_ball, play_shot
from ninepool_ti.io import animation as replay
from ninepool_ti.io.render import BALL_COLOURS, Canvas
from ninepool_ti.physics.table import make_table

TABLE = make_table("9ft")
PX = 120  # small frames keep the test fast
FPS = 10


@pytest.fixture(scope="module")
def game():
    """The break and one shot at the ball on along its easiest macro (simulated, traced)."""
    g = new_game(np.random.default_rng(0), TABLE)
    g = place_cue_ball(g, [0.635, 0.5], TABLE)
    aim = np.degrees(np.arctan2(*(g.balls[1] - g.balls[0])[::-1]))
    g, brk = play_shot(g, [6.0, aim, 0.0, 0.0, 0.0], table=TABLE, trace=True)
    m = macros(g.balls, g.on_table, TABLE)[0]
    g, shot = play_shot(g, [natural_speed(m), m.phi, 0, 0, 0], table=TABLE, trace=True)
    shot.macro = m
    recs = [brk, shot]
    for r in recs:
        assert r.results.on_table[0, 0]  # the cue ball stays up: its final pixel is checkable
    assert (brk.results.pocket[0, 1:] >= 0).any()  # the break pots a ball
    return recs


@pytest.fixture(scope="module")
def fps_frames(game):
    return replay.frames_for_records(game, TABLE, mode="fps", fps=FPS, px_per_m=PX)


def cue_pixel_ok(frame, xy):
    c, r = replay.frame_pixel(xy, TABLE, PX)
    got = frame[r, c].astype(int)
    return np.abs(got - np.array(BALL_COLOURS[0])).max() <= 25


def test_event_mode_one_frame_per_event(game):
    frames = replay.frames_for_records(game, TABLE, mode="event", px_per_m=PX)
    assert len(frames) == sum(int(r.results.trace.length[0]) for r in game)
    canvas = Canvas(TABLE, PX)
    assert frames[0].shape == (canvas.height + replay.CAPTION_H, canvas.width, 3)
    # The first frame is the break's strike (balls where they started), the last at rest.
    assert cue_pixel_ok(frames[0], game[0].before.balls[0])
    assert cue_pixel_ok(frames[-1], game[-1].results.final_xy[0, 0])


def test_fps_mode_frame_count_matches_simulated_time(game, fps_frames):
    total = sum(float(r.results.t_total[0]) for r in game)
    assert abs(len(fps_frames) - total * FPS) <= 2 * len(game)
    want = sum(int(round(float(r.results.t_total[0]) * FPS)) + 1 for r in game)
    assert len(fps_frames) == want
    held = replay.frames_for_records(game, TABLE, mode="fps", fps=FPS, px_per_m=PX, hold=0.5)
    assert len(held) == want + 5 * len(game)


def test_last_frames_show_the_final_positions(game, fps_frames):
    shot = game[-1]
    assert cue_pixel_ok(fps_frames[-1], shot.results.final_xy[0, 0])
    # First frame of the second shot: the cue ball where that shot starts.
    first_of_2 = int(round(float(game[0].results.t_total[0]) * FPS)) + 1
    assert cue_pixel_ok(fps_frames[first_of_2], shot.before.balls[0])
    assert not cue_pixel_ok(fps_frames[-1], shot.before.balls[0])
    # The positions the frames use end exactly at the simulated rest positions.
    tr = shot.results.trace
    xy, vis = replay.ball_positions(tr, 0, [float(shot.results.t_total[0]) + 1.0])
    on = shot.results.on_table[0]
    np.testing.assert_allclose(xy[0][on], shot.results.final_xy[0][on], atol=1e-9)
    np.testing.assert_array_equal(vis[0] & shot.before.on_table, on)


def test_pocketed_balls_disappear_after_they_drop(game):
    res = game[0].results
    b = int(np.nonzero(res.pocket[0, 1:] >= 0)[0][0]) + 1
    t_drop = float(res.pocket_time[0, b])
    _, vis = replay.ball_positions(res.trace, 0, [0.0, t_drop - 1e-3, t_drop + 1e-3, 100.0])
    assert vis[:, b].tolist() == [True, True, False, False]


def test_captions_name_shot_player_and_outcome(game):
    c0 = replay.caption(game[0], 0)
    assert c0.startswith("shot 1: player 1, break") and "legal" in c0
    pots = [str(b) for b, _, _ in game[0].results.pocketed(0) if b > 0]
    assert "pots " + " ".join(pots) in c0
    c1 = replay.caption(game[1], 1)
    assert c1.startswith(f"shot 2: player 1, {game[1].before.ball_on}-ball")
    foul = SimpleNamespace(
        before=game[1].before,
        results=game[1].results,
        verdict=SimpleNamespace(foul="scratch", game_over=False, winner=None),
    )
    assert replay.caption(foul).endswith("foul: scratch")


def test_gif_and_mp4_written_and_readable(tmp_path, fps_frames):
    gif = replay.write_animation(fps_frames, tmp_path / "game.gif", FPS)
    with Image.open(gif) as im:
        assert im.n_frames == len(fps_frames)
        assert im.info.get("loop") == 0
        assert im.size == fps_frames[0].shape[1::-1]
    mp4 = replay.write_animation(fps_frames, tmp_path / "game.mp4", FPS)
    cap = cv2.VideoCapture(str(mp4))
    assert cap.isOpened()
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == len(fps_frames)
    ok, frame = cap.read()
    cap.release()
    h, w = fps_frames[0].shape[:2]
    assert ok and frame.shape[:2] == (h + h % 2, w + w % 2)


def test_bad_suffix_and_bad_records_raise(tmp_path, game, fps_frames):
    with pytest.raises(NinepoolError, match=r"\.gif or \.mp4"):
        replay.write_animation(fps_frames[:2], tmp_path / "game.avi", FPS)
    with pytest.raises(NinepoolError, match=r"\.gif or \.mp4"):
        replay.render_game(game, TABLE, tmp_path / "game.png")
    with pytest.raises(NinepoolError):
        replay.write_animation([], tmp_path / "game.gif", FPS)
    untraced = SimpleNamespace(before=game[0].before, results=SimpleNamespace(trace=None))
    with pytest.raises(NinepoolError, match="trace=True"):
        replay.frames_for_records([untraced], TABLE)
    with pytest.raises(NinepoolError, match="mode"):
        replay.frames_for_records(game, TABLE, mode="slow")


def test_max_frames_keeps_first_and_last(game):
    frames = replay.frames_for_records(game, TABLE, mode="event", px_per_m=PX, max_frames=5)
    assert len(frames) == 5
    assert cue_pixel_ok(frames[0], game[0].before.balls[0])
    assert cue_pixel_ok(frames[-1], game[-1].results.final_xy[0, 0])


def test_render_game_and_game_picture(tmp_path, game):
    out = replay.render_game(game, TABLE, tmp_path / "g.gif", mode="event", fps=5, px_per_m=80)
    with Image.open(out) as im:
        assert im.n_frames > 1
    png = tmp_path / "game.png"
    c = replay.game_picture(game, TABLE, png, px_per_m=150)
    back = cv2.imread(str(png))
    assert back.shape == (c.height, c.width, 3)
    # Each shot's start is marked with a grey numbered cue ball.
    for rec in game:
        u, v = c.px(rec.before.balls[0])
        assert np.abs(back[v, u].astype(int) - 150).max() < 60
