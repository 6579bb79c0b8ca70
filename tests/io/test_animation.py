"""Replays of a game (ninepool_ti.io.animation) on a tiny two-shot game: frames, headers that
tell the game as it unfolds, GIF and H.264 MP4 files, and the one-picture summary (Fig. 5)."""

from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from helpers import two_shot_game
from PIL import Image

from ninepool_ti.errors import NinepoolError
from ninepool_ti.io import animation as replay
from ninepool_ti.io.render import BALL_COLOURS
from ninepool_ti.physics.table import make_table

TABLE = make_table("9ft")
PX = 120  # small frames keep the test fast
FPS = 10


@pytest.fixture(scope="module")
def game():
    """The break and one shot at the ball on along its easiest macro (simulated, traced)."""
    brk, shot = recs = two_shot_game(TABLE)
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


def assert_picture(img, shape):
    """The picture has the expected size and is not blank: many colours, much of it drawn."""
    assert img.shape == shape
    assert img.reshape(-1, 3).std(0).max() > 20
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50


def test_event_mode_one_frame_per_event(game):
    frames = replay.frames_for_records(game, TABLE, mode="event", px_per_m=PX)
    assert len(frames) == sum(int(r.results.trace.length[0]) for r in game)
    canvas = replay.frame_canvas(TABLE, PX)
    assert frames[0].shape == (canvas.height, canvas.width, 3)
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


def header_text(rec, label, t, at_rest, names=("greedy",)):
    return [w for w, _ in replay.header_lines(rec, label, t, at_rest, names)]


def test_headers_tell_the_game_as_it_unfolds(game):
    brk, shot = game
    assert replay.shot_labels(game) == ["break", "shot 1"]  # as `ninepool play` counts
    # At t = 0 nothing gives the outcome away: no pocket, no verdict.
    first = header_text(brk, "break", 0.0, False)
    assert first[0] == "break" and first[2] == "t = 0.00 s"
    b, p, t_drop = brk.results.pocketed(0)[0]
    words = replay.pocket_words(b, p)
    assert words.endswith(" pocket") and str(b) in words  # "5 in top-left pocket", not "pots 5"
    before = header_text(brk, "break", t_drop - 1e-3, False)
    after = header_text(brk, "break", t_drop + 1e-3, False)
    assert words not in before[2] and words in after[2]
    # At rest the call appears; the shooter is named, never a fixed "player 1".
    rest = header_text(shot, "shot 1", float(shot.results.t_total[0]), True)
    on = shot.before.ball_on
    assert rest[0] == f"shot 1: greedy, ball on {on}"
    assert rest[1].startswith(f"aims: the {on} into the ")  # the macro, known before the shot
    v = shot.verdict
    if v.continues:
        assert rest[2].startswith("legal: ") and rest[2].endswith("greedy shoots again")
    assert header_text(shot, "shot 1", 0.0, False, names=None)[0].startswith("shot 1: player 1")
    foul = SimpleNamespace(
        before=shot.before,
        results=shot.results,
        verdict=SimpleNamespace(foul="scratch", game_over=False, winner=None, continues=False),
    )
    words, colour = replay.call_words(foul, ("greedy",))
    assert words.startswith("foul: scratch") and colour == replay.BAD
    won = SimpleNamespace(
        before=shot.before,
        results=shot.results,
        verdict=SimpleNamespace(foul=None, game_over=True, winner="shooter", continues=False),
    )
    assert replay.call_words(won, ("greedy",))[0].endswith("greedy wins")


def test_header_changes_only_when_the_game_does(fps_frames, game):
    """The header strip of the first frame differs from a frame after the break's first pot
    (time and the rack row change), and the frames are big enough to read ball numbers."""
    c = replay.frame_canvas(TABLE, PX)
    assert fps_frames[0].shape == (c.height, c.width, 3)
    assert c.header == 22 * replay.HEADER_ROWS + 6
    assert not np.array_equal(fps_frames[0][: c.header], fps_frames[5][: c.header])
    # The default replay scale draws balls 9 px in radius (numbers about 10 px tall).
    assert replay.frame_canvas(TABLE).r_px >= 9


def test_gif_written_and_readable(tmp_path, fps_frames):
    gif = replay.write_animation(fps_frames, tmp_path / "game.gif", FPS)
    with Image.open(gif) as im:
        assert im.n_frames == len(fps_frames)
        assert im.info.get("loop") == 0
        assert im.size == fps_frames[0].shape[1::-1]
        im.seek(im.n_frames // 2)
        assert_picture(np.asarray(im.convert("RGB")), fps_frames[0].shape)


def test_mp4_is_h264_that_browsers_play(tmp_path, fps_frames):
    import av

    mp4 = replay.write_animation(fps_frames, tmp_path / "game.mp4", FPS)
    h, w = fps_frames[0].shape[:2]
    with av.open(str(mp4)) as box:
        assert box.format.name.split(",")[0] == "mov"
        vs = box.streams.video[0]
        assert vs.codec_context.name == "h264"  # not MPEG-4 Part 2 ("mpeg4")
        assert vs.codec_context.pix_fmt == "yuv420p"
        assert (vs.width, vs.height) == (w + w % 2, h + h % 2)
        assert vs.average_rate == FPS
        decoded = [f.to_ndarray(format="bgr24") for f in box.decode(video=0)]
    assert len(decoded) == len(fps_frames)
    mid = len(decoded) // 2
    assert_picture(decoded[mid], (h + h % 2, w + w % 2, 3))
    # Lossy but faithful: the decoded frame is close to the one written.
    diff = np.abs(decoded[mid][:h, :w].astype(int) - fps_frames[mid].astype(int))
    assert diff.mean() < 4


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
    c = replay.game_picture(game, TABLE, png, px_per_m=150, names=("greedy",))
    back = cv2.imread(str(png))
    assert_picture(back, (c.height, c.width, 3))
    assert c.header > 0 and c.px([0.0, TABLE.l])[1] > c.header  # words above the table
    # Each shot's start is a ring in the shot's colour around an empty centre (not a ball:
    # the picture shows the cloth there, not a grey disc that looks like another ball).
    for i, rec in enumerate(game):
        u, v = c.px(rec.before.balls[0])
        ring = np.array(replay.SHOT_COLOURS[i])
        on_ring = back[v, u + c.r_px + 1].astype(int)
        assert np.abs(on_ring - ring).max() < 60
        assert np.abs(back[v, u].astype(int) - 150).max() > 40 or i == 0


def test_game_picture_counts_shots_as_the_cli_does(game):
    """`ninepool play` says "ran out in N shot(s)" counting the shots after the break."""
    rows = replay.game_summary(game, ("greedy",))
    assert rows[0][0] == "break + 1 shot by greedy"
    assert rows[1][0] == "last: " + replay.call_words(game[-1], ("greedy",))[0]
    assert replay.game_summary(game[1:])[0][0] == "1 shot"


def test_a_long_call_wraps_onto_more_header_rows_instead_of_running_off_the_picture(
    game, monkeypatch
):
    from ninepool_ti.io.render import fit_scale, wrap_to_fit

    call = (
        "foul: scratch (cue ball pocketed); 6 in bottom-left pocket, 1 in bottom-right "
        "pocket, cue ball in bottom-left pocket"
    )
    lines = wrap_to_fit("last: " + call, 300)
    assert len(lines) >= 2 and all(fit_scale(x, 300, smallest=0.0) >= 0.4 for x in lines)
    assert " ".join(lines) == "last: " + call  # nothing lost, in order
    assert wrap_to_fit("short", 300) == ["short"]
    short = replay.game_picture(game, TABLE, None, px_per_m=150)
    monkeypatch.setattr(replay, "call_words", lambda rec, names=None: (call, (0, 0, 255)))
    long = replay.game_picture(game, TABLE, None, px_per_m=150)
    assert long.header > short.header  # more rows, not a smaller font than can be read
