import numpy as np
import pytest

from ninepool_ti.errors import ConfigError
from ninepool_ti.physics.noise import FASTFIZ, SCALE_MAX, get_noise, normals


def test_noise_is_a_function_of_seed_and_shot_index_only():
    idx = np.arange(1000)
    a = normals(7, idx, 5)
    b = normals(7, idx[500:501], 5)
    assert np.array_equal(a[500], b[0])
    assert not np.array_equal(normals(8, idx, 5), a)


def test_normals_have_unit_variance_and_no_correlation():
    z = normals(3, np.arange(200_000), 5)
    assert abs(z.mean()) < 0.01
    assert np.allclose(z.std(0), 1, atol=0.01)
    c = np.corrcoef(z.T)
    assert np.abs(c - np.eye(5)).max() < 0.01


def test_fastfiz_sigmas_and_clipping():
    act = np.tile([2.0, 90.0, 0.0, 0.0, 0.58], (50_000, 1))
    out = FASTFIZ.apply(act, seed=1)
    assert np.std(out[:, 1]) == np.float64(np.std(out[:, 1]))
    assert abs(np.std(out[:, 1]) - 0.125) < 0.003
    assert abs(np.std(out[:, 0]) - 0.075) < 0.002
    assert (out[:, 2] >= 0).all()
    # Strictly valid for simulate_shots' miscue check (a^2 + b^2 <= 0.36), not just close.
    assert (out[:, 3] ** 2 + out[:, 4] ** 2 <= 0.36).all()
    half = get_noise("fastfiz*0.5").apply(act, seed=1)
    assert abs(np.std(half[:, 1]) - 0.0625) < 0.002


@pytest.mark.parametrize(
    "spec", ["fastfiz*nan", "fastfiz*inf", "fastfiz*-1", "fastfiz*", "fastfiz* 2", "fastfiz*1e9"]
)
def test_a_noise_scale_is_a_finite_number_in_range(spec):
    with pytest.raises(ConfigError, match="noise scale"):
        get_noise(spec)


@pytest.mark.parametrize("spec", ["none*2", "none*0", "none*"])
def test_no_noise_takes_no_scale(spec):
    # "none*2" was a model of zero spreads that the planners took for noise (is_noisy).
    with pytest.raises(ConfigError, match="'none' takes no scale"):
        get_noise(spec)


@pytest.mark.parametrize("spec", ["fastfiz*0", "fastfiz*0.0", "fastfiz*-0"])
def test_a_scale_of_zero_is_refused(spec):
    # A model of zero spreads counted as noise: the planners switched on their noisy defaults
    # (wider spread, halving, searched placement) for exact shots.
    with pytest.raises(ConfigError, match="is no noise: give none"):
        get_noise(spec)


def test_a_small_scale_or_the_maximum_is_a_model():
    assert np.allclose(get_noise("fastfiz*0.001").sigmas, 0.001 * FASTFIZ.sigmas)
    top = get_noise(f"fastfiz*{SCALE_MAX:g}")
    assert np.allclose(top.sigmas, SCALE_MAX * FASTFIZ.sigmas)
    act = top.apply(np.array([[1.0, 0.0, 0.0, 0.0, 0.0]] * 64), seed=3)
    assert np.isfinite(act).all() and (act[:, 0] > 0).all()
