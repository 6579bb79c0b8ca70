"""Files and pictures: shot files and result JSON, shot pictures, game animations, replay pages,
plots."""

from ninepool_ti.io.animation import game_picture, render_game, write_animation
from ninepool_ti.io.html import replay_page, write_replay, write_shot_page
from ninepool_ti.io.plots import plot_hist
from ninepool_ti.io.render import shot_picture
from ninepool_ti.io.shotfile import (
    ShotBatch,
    load_shots,
    parse_shots,
    read_text,
    result_records,
    shot_summary,
)

__all__ = [
    "ShotBatch",
    "load_shots",
    "parse_shots",
    "read_text",
    "shot_summary",
    "result_records",
    "shot_picture",
    "render_game",
    "game_picture",
    "write_animation",
    "replay_page",
    "write_replay",
    "write_shot_page",
    "plot_hist",
]
