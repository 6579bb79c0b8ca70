"""QPiNet: shapes, bounds, the residual policy at init, the paper's sizes by hand."""

import numpy as np
import pytest
import torch

from learn.nets import SMALL, NetConfig, QPiNet, build_net, default_micros
from ninepool_ti.game.features import N_PLANES, H, W
from ninepool_ti.game.search_game import MICRO_HIGH, MICRO_LOW

LOW = torch.tensor(MICRO_LOW, dtype=torch.float32)
HIGH = torch.tensor(MICRO_HIGH, dtype=torch.float32)
TINY = dict(channels=(4, 4, 8, 8, 8, 8), dense=16)


def planes(b, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.rand(b, N_PLANES, H, W, generator=g)


def test_paper_conv_sizes_and_parameter_count_by_hand():
    cfg = NetConfig()
    # n -> floor((n + 2*(k//2) - k) / s) + 1: 125 -> 42 -> 14, 62 -> 21 -> 7 (stride 3, k 7),
    # then 'same' convolutions keep 14 x 7.
    assert cfg.conv_shapes() == [
        (64, 42, 21),
        (64, 14, 7),
        (128, 14, 7),
        (128, 14, 7),
        (256, 14, 7),
        (256, 14, 7),
    ]
    assert cfg.flat_size == 256 * 14 * 7 == 25088
    net = QPiNet(cfg)
    with torch.no_grad():
        assert tuple(net.convs(planes(1)).shape) == (1, 256, 14, 7)
    by_hand = (
        (10 * 64 * 49 + 64)
        + (64 * 64 * 49 + 64)
        + (64 * 128 * 25 + 128)
        + (128 * 128 * 25 + 128)
        + (128 * 256 * 9 + 256)
        + (256 * 256 * 9 + 256)
        + (25088 * 512 + 512)  # dense
        + (512 + 1)  # Q head
        + (512 * 5 + 5)  # pi head
    )
    assert by_hand == 14_580_742
    assert net.count_parameters() == by_hand


@pytest.mark.parametrize("cfg", [None, SMALL], ids=["paper", "small"])
def test_output_shapes(cfg):
    net = build_net(cfg)
    with torch.no_grad():
        q, pi = net(planes(3))
        v = net.value(planes(3))
    assert q.shape == (3,) and v.shape == (3,) and pi.shape == (3, 5)
    assert torch.allclose(q, v)
    assert q.dtype == pi.dtype == torch.float32


def test_small_config_sizes():
    net = build_net(SMALL)
    assert net.cfg.conv_shapes()[-1] == (64, 14, 7)
    assert net.count_parameters() < 1_000_000


def test_untrained_q_near_zero_and_absolute_pi_mid_box():
    net = build_net(TINY)
    with torch.no_grad():
        q, pi = net(planes(4))
    assert q.abs().max() < 1e-2
    mid = (LOW + HIGH) / 2
    assert torch.allclose(pi, mid.expand(4, 5), atol=1e-2 * float((HIGH - LOW).max()))


def saturate(net):
    with torch.no_grad():
        for head in (net.q_head, net.pi_head):
            head.weight.normal_(0, 1e3)
            head.bias.zero_()


def test_q_and_absolute_pi_stay_in_bounds_for_extreme_inputs():
    torch.manual_seed(0)
    net = build_net(TINY)
    saturate(net)
    x = torch.cat([planes(4) * 1e4, -planes(4, 1) * 1e4, torch.zeros(1, N_PLANES, H, W)])
    with torch.no_grad():
        q, pi = net(x)
    assert torch.all(q >= -1) and torch.all(q <= 1)
    assert torch.all(pi >= LOW) and torch.all(pi <= HIGH)
    # the heads really saturate (the test would mean nothing on outputs near the middle)
    assert (q.abs() > 0.99).any()
    assert ((pi == LOW) | (pi == HIGH)).any()


def test_residual_pi_at_init_is_the_default_micro():
    torch.manual_seed(1)
    net = build_net(TINY, policy_residual=True)
    g = torch.Generator().manual_seed(2)
    default = LOW + torch.rand(6, 5, generator=g) * (HIGH - LOW)
    with torch.no_grad():
        q, pi = net(planes(6), default)
    assert (pi - default).abs().max() < 1e-2
    assert q.abs().max() < 1e-2
    with pytest.raises(ValueError):
        net(planes(6))


def test_residual_pi_is_bounded_and_clipped_to_the_box():
    torch.manual_seed(3)
    net = build_net(TINY, policy_residual=True)
    saturate(net)
    # defaults on, inside and beyond the bounds
    default = torch.stack([LOW, HIGH, LOW - 5, HIGH + 5, (LOW + HIGH) / 2])
    with torch.no_grad():
        _, pi = net(planes(5) * 1e3, default)
    assert torch.all(pi >= LOW) and torch.all(pi <= HIGH)
    # away from the bounds the correction is at most residual_scale
    scale = torch.tensor(net.cfg.residual_scale)
    assert torch.all((pi[4] - default[4]).abs() <= scale + 1e-5)
    assert ((pi[4] - default[4]).abs() > 0.9 * scale).any()


def test_build_net_from_dict_round_trip_and_errors():
    cfg = NetConfig(**SMALL, policy_residual=True)
    net = build_net(cfg.to_dict())
    assert net.cfg == cfg
    with pytest.raises(ValueError):
        build_net({"channels": (8, 8), "kernels": (3,), "strides": (1, 1)})
    with pytest.raises(ValueError):
        build_net({"no_such_field": 1})


def test_default_micros_are_in_the_box():
    from ninepool_ti.game.omega.geometry import macros_batch
    from ninepool_ti.game.racks import random_layouts

    balls = random_layouts(2, np.random.default_rng(0))
    ms = [m for ms in macros_batch(balls, np.ones((2, 10), bool)) for m in ms]
    d = default_micros(ms)
    assert d.shape == (len(ms), 5) and d.dtype == np.float32
    assert np.all(d >= MICRO_LOW - 1e-6) and np.all(d <= MICRO_HIGH + 1e-6)
    assert np.all(d[:, [0, 2, 3, 4]] == 0) and np.all(d[:, 1] > 0.3 - 1e-6)


def test_q_residual_starts_at_the_heuristic_prior_and_stays_in_range():
    import torch

    from learn.nets import build_net, prior_q
    from ninepool_ti.game.omega.geometry import Macro

    net = build_net(channels=(4, 4, 4, 4, 4, 4), dense=8, q_residual=True)
    x = torch.rand(3, 10, 125, 62)
    easy = Macro("direct", 0, 0.0, 0.0, 0.3, 0.3, 40.0, np.zeros((2, 2)), 1)
    hard = Macro("bank", 0, 0.0, 0.0, 1.0, 1.5, 3000.0, np.zeros((2, 2)), 1)
    prior = torch.from_numpy(prior_q([easy, hard, hard], 0.15))
    assert prior[0] > 0.99 and prior[1] < 0.0  # easy shots near 1, hard ones below 0
    q = net.value(x, prior)
    assert torch.allclose(q, prior, atol=1e-2)
    with torch.no_grad():
        net.q_head.bias.fill_(10.0)
    assert (net.value(x, prior) <= 1.0).all()
    with pytest.raises(ValueError):
        net.value(x)


def test_logit_q_residual_keeps_a_gradient_where_the_clamp_form_has_none():
    """Targets below the prior (-0.8 under noise against a prior near 1): the clamp form's
    step drives tanh(z) to -1 and then passes no gradient, the logit form keeps learning."""
    import torch

    from learn.nets import build_net, prior_q
    from ninepool_ti.game.omega.geometry import Macro

    easy = Macro("direct", 0, 0.0, 0.0, 0.3, 0.3, 40.0, np.zeros((2, 2)), 1)
    hard = Macro("bank", 0, 0.0, 0.0, 1.0, 1.5, 3000.0, np.zeros((2, 2)), 1)
    prior = torch.from_numpy(prior_q([easy, hard], 0.15))
    x = torch.rand(2, 10, 125, 62)
    nets = {}
    for form in ("clamp", "logit"):
        torch.manual_seed(0)
        net = build_net(channels=(4, 4, 4, 4, 4, 4), dense=8, q_residual=True, q_residual_form=form)
        assert torch.allclose(net.value(x, prior), prior, atol=1e-2)  # both start at the prior
        with torch.no_grad():
            net.q_head.bias.fill_(-6.0)  # where the clamp form ends after many such steps
        q = net.value(x, prior)
        ((q - torch.tensor([0.5, -0.5])) ** 2).sum().backward()
        nets[form] = (q.detach(), float(net.q_head.bias.grad.abs().sum()))
    q_clamp, g_clamp = nets["clamp"]
    q_logit, g_logit = nets["logit"]
    # The clamp form: Q is the prior minus 1, clipped, and no gradient leads back.
    assert torch.allclose(q_clamp, torch.clamp(prior - 1.0, -1.0, 1.0), atol=1e-4)
    assert g_clamp < 1e-3
    # The logit form: inside (-1, 1), still ordered by the prior, still learning.
    assert ((q_logit > -1.0) & (q_logit < 1.0)).all() and q_logit[0] > q_logit[1]
    assert g_logit > 1e-2
    with pytest.raises(ValueError, match="q_residual_form"):
        build_net(q_residual=True, q_residual_form="affine")


def test_logit_q_learns_how_much_of_the_prior_to_keep():
    """w in tanh(w atanh(prior) + z) starts at 1, is trained, and a logit-form state dict
    written without it loads as w = 1 (what it meant)."""
    import torch

    from learn.nets import build_net

    cfg = dict(channels=(4, 4, 4, 4, 4, 4), dense=8, q_residual=True, q_residual_form="logit")
    net = build_net(**cfg)
    assert net.q_prior_scale.item() == 1.0 and net.q_prior_scale.requires_grad
    x, prior = torch.rand(4, 10, 125, 62), torch.tensor([0.99, 0.5, -0.5, -0.99])
    (net.value(x, prior) ** 2).sum().backward()  # Q -> 0 asks for a smaller w
    assert float(net.q_prior_scale.grad) > 0
    old = {k: v for k, v in net.state_dict().items() if k != "q_prior_scale"}
    with torch.no_grad():
        net.q_prior_scale.fill_(0.3)
    net.load_state_dict(old)
    assert net.q_prior_scale.item() == 1.0
    assert not hasattr(build_net(**{**cfg, "q_residual_form": "clamp"}), "q_prior_scale")


def test_kalman_trend_follows_a_noisy_decay_and_finds_convergence():
    from learn.plots import convergence_step, kalman_trend

    rng = np.random.default_rng(0)
    t = np.arange(400)
    truth = 0.05 + 0.5 * np.exp(-t / 40)
    level, slope = kalman_trend(truth + rng.normal(0, 0.02, len(t)))
    assert np.abs(level[100:] - truth[100:]).mean() < 0.01
    conv = convergence_step(level)
    # 90% of the decrease is done at t = 40 ln 10 = 92.
    assert conv is not None and 60 < conv < 200
    assert abs(slope[-50:]).mean() < 1e-3


def test_trunk_pairs_equals_the_trunk_of_the_stacked_pairs():
    # The first convolution split into a per-state and a per-pair part gives the trunk of
    # the stacked (state, macro) inputs, up to float rounding, in either memory layout.
    torch.manual_seed(3)
    net = build_net(SMALL).eval()
    g = torch.Generator().manual_seed(4)
    states = torch.rand(3, N_PLANES, H, W, generator=g)
    states[:, 6] = 0.0
    paths = (torch.rand(5, H, W, generator=g) > 0.97).float()
    rows = torch.tensor([0, 0, 2, 1, 2])
    x = states[rows].clone()
    x[:, 6] = paths
    with torch.no_grad():
        want = net.trunk(x)
        got = net.trunk_pairs(states, paths, rows, 6)
        assert got.shape == want.shape
        torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-5)
        # A wrong path plane index gives other features (the split is not a no-op).
        assert not torch.allclose(net.trunk_pairs(states, paths, rows, 5), want, atol=1e-4)
        # Channels-last weights and NCHW input (or the reverse) give the same trunk.
        torch.testing.assert_close(net.trunk(x.contiguous()), want)
    with pytest.raises(ValueError, match="path"):
        net.trunk_pairs(states, paths[:, :10], rows, 6)
