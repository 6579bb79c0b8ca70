import numpy as np
import pytest

from ninepool_ti import InputError, make_table
from ninepool_ti.game.racks import rack_nine

R = 0.028575


def test_seven_foot_table_keeps_the_pocket_cuts():
    t9, t7 = make_table("9ft"), make_table("7ft")
    assert t7.w == pytest.approx(0.9906) and t7.l == pytest.approx(1.9812)
    # Corner pocket rt sits at the same offset from its corner on both tables.
    assert t7.pockets[5, :2] - [t7.w, t7.l] == pytest.approx(t9.pockets[5, :2] - [t9.w, t9.l])
    assert t7.pockets[3, 1] == pytest.approx(t7.l / 2)
    with pytest.raises(InputError):
        make_table("12ft")


def test_on_cloth():
    t = make_table("9ft")
    pts = np.array([[0.5, 0.5], [R, 0.5], [R * 0.9, 0.5], [-0.01, 1.0], [0.6, 2.6], [0.635, 1.27]])
    assert list(t.on_cloth(pts, R)) == [True, True, False, False, False, True]


def test_rack_is_frozen_with_one_on_the_foot_spot_and_nine_in_the_middle():
    t = make_table("9ft")
    rack = rack_nine(np.random.default_rng(0))
    assert rack[1] == pytest.approx(t.foot_spot)
    centre = rack[1:].mean(0)
    assert rack[9] == pytest.approx(centre)
    d = np.linalg.norm(rack[1:, None] - rack[None, 1:], axis=-1)
    near = d[(d > 0) & (d < 2 * R + 1e-4)]
    assert len(near) == 2 * 16 and np.allclose(near, 2 * R + 2e-6)


def test_kernel_env_is_the_head_then_the_table_built_once_per_key():
    from ninepool_ti.physics.params import DEFAULT, PhysicsParams

    t = make_table("7ft")
    env = t.kernel_env((1.0, 2.0))
    n_lin, n_jaw = len(t.linear), len(t.jaws)
    assert env[:4].tolist() == [1.0, 2.0, n_lin, n_jaw]
    np.testing.assert_array_equal(env[4 : 4 + 4 * n_lin], t.linear.ravel())
    np.testing.assert_array_equal(env[-18:], t.pockets.ravel())
    assert t.kernel_env((1.0, 2.0)) is env  # cached on the table
    assert t.kernel_env((1.0, 3.0))[1] == 3.0
    other = PhysicsParams(max_events=7)
    a = t.kernel_env(DEFAULT.pack, key=("physics", DEFAULT))
    b = t.kernel_env(other.pack, key=("physics", other))
    assert a[:24].tolist() == DEFAULT.pack().tolist() and b[:24].tolist() == other.pack().tolist()
    assert make_table("7ft").kernel_env((1.0, 2.0)) is not env  # per table object


def test_kernel_env_needs_a_key_for_a_callable_head():
    table = make_table("9ft")
    with pytest.raises(TypeError, match="key"):
        table.kernel_env(lambda: [1.0, 2.0])
    env = table.kernel_env(lambda: [1.0, 2.0], key="k")
    assert env[:2].tolist() == [1.0, 2.0] and table.kernel_env(lambda: [9.0], key="k") is env
