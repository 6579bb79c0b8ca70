"""NetEvaluator: the net's Q and pi for every (state, macro) pair, as the search asks them."""

import numpy as np
import torch

from learn.net_evaluator import NetEvaluator
from learn.nets import SMALL, build_net, default_micros, prior_q
from ninepool_ti.game.features import features
from ninepool_ti.game.omega.geometry import macros_batch
from ninepool_ti.game.state import GameState
from ninepool_ti.physics.table import make_table

TABLE = make_table("9ft")


def states_and_macros(n=3, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        balls = np.stack([rng.uniform(0.1, 1.17, 10), rng.uniform(0.1, 2.44, 10)], 1)
        if min(np.hypot(*(balls[i] - balls[j])) for i in range(10) for j in range(i)) > 0.07:
            out.append(balls)
    balls = np.stack(out)
    on = np.ones((n, 10), bool)
    on[n - 1, 1:4] = False
    return balls, on, macros_batch(balls, on, TABLE, max_per_state=6)


def test_q_and_policy_are_the_nets_outputs_on_the_stacked_planes():
    torch.manual_seed(1)
    net = build_net(SMALL, q_residual=True, policy_residual=True, head_init_scale=1.0)
    ev = NetEvaluator(net, TABLE, max_batch=4)  # chunks of one state, or of several
    balls, on, ms = states_and_macros()
    ms[2] = []
    states = [GameState(balls[i], on[i]) for i in range(3)]
    q = ev.q(states, ms)
    x, si = features(balls, on, ms, TABLE)
    flat = [m for o in ms for m in o]
    with torch.no_grad():
        want_q, want_pi = net.eval()(
            torch.from_numpy(x),
            torch.from_numpy(default_micros(flat)),
            torch.from_numpy(prior_q(flat, net.cfg.q_prior_sigma_deg)),
        )
    assert [len(v) for v in q] == [len(o) for o in ms] and len(q[2]) == 0
    np.testing.assert_allclose(np.concatenate(q), want_q.numpy(), atol=2e-5)
    assert np.abs(np.concatenate(q)).max() > 1e-3  # not a net that says 0 everywhere
    for chunk in (1, 7, 256):  # one state a chunk, several, all at once
        again = NetEvaluator(net, TABLE, max_batch=chunk).q(states, ms)
        np.testing.assert_allclose(np.concatenate(again), want_q.numpy(), atol=2e-5)
    pi = ev.policy(states[0], ms[0])
    np.testing.assert_allclose(pi, want_pi.numpy()[si == 0], atol=2e-5)
    assert ev.images == len(flat) + len(ms[0])


def test_the_roots_policy_comes_from_the_roots_q_pass():
    torch.manual_seed(2)
    net = build_net(SMALL, policy_residual=True, head_init_scale=1.0)
    ev = NetEvaluator(net, TABLE)
    balls, on, ms = states_and_macros(1, seed=3)
    root = GameState(balls[0], on[0])
    ev.q([root], [ms[0]])
    n = ev.images
    pi = ev.policy(root, ms[0])
    assert ev.images == n  # no second forward pass
    fresh = NetEvaluator(net, TABLE).policy(root, ms[0])
    np.testing.assert_array_equal(pi, fresh)
    # Used once: asked again (or for another state), it runs the net.
    ev.policy(root, ms[0])
    assert ev.images == n + len(ms[0])


def _zero_q_head(net):
    with torch.no_grad():
        net.q_head.weight.zero_()
        net.q_head.bias.zero_()
    return net


def test_q_is_prior_only_where_the_correction_is_zero_whatever_the_planes():
    torch.manual_seed(4)
    live = build_net(SMALL, q_residual=True, head_init_scale=1.0)
    assert not live.q_is_prior()
    assert _zero_q_head(live).q_is_prior()  # what learn.weights --q-head prior writes
    assert build_net(SMALL, q_residual=True, q_residual_scale=0.0, head_init_scale=1.0).q_is_prior()
    logit = _zero_q_head(build_net(SMALL, q_residual=True, q_residual_form="logit"))
    assert logit.q_is_prior()
    with torch.no_grad():
        logit.q_prior_scale.fill_(0.6)  # the prior shrunk: Q is no longer the prior
    assert not logit.q_is_prior()
    assert not _zero_q_head(build_net(SMALL)).q_is_prior()  # the paper's Q: tanh(0) = 0, no prior


def test_next_states_of_a_prior_q_net_skip_the_net_with_the_same_values():
    torch.manual_seed(5)
    for form in ("clamp", "logit"):
        net = build_net(SMALL, q_residual=True, q_residual_form=form, policy_residual=True)
        _zero_q_head(net)
        balls, on, ms = states_and_macros(3, seed=6)
        states = [GameState(balls[i], on[i]) for i in range(3)]
        fast = NetEvaluator(net, TABLE)
        q = fast.q(states, ms)
        assert fast.images == 0 and fast.prior_only == sum(map(len, ms))  # no planes, no trunk
        full = NetEvaluator(net, TABLE)
        full.net.q_is_prior = lambda: False  # the path every other net takes
        want = full.q(states, ms)
        assert full.images == sum(map(len, ms))
        for a, b in zip(q, want):
            np.testing.assert_array_equal(a, b)  # bit for bit
        assert np.ptp(np.concatenate(q)) > 0.1  # the prior varies: not a constant
        # The root comes alone, and its pi is asked next: that still goes through the net.
        root = NetEvaluator(_zero_q_head(net), TABLE)
        del net.q_is_prior
        root.q(states[:1], ms[:1])
        assert root.images == len(ms[0])
        np.testing.assert_array_equal(root.policy(states[0], ms[0]), full.policy(states[0], ms[0]))


def test_the_inputs_go_where_the_net_is_now():
    """A player made before its net moved (the training run's learner moves the net to its
    device after self-play's player exists; on CUDA, from the CPU) feeds the net where its
    weights are now, not where they were when the player was made."""
    from learn.agent import RLAgent
    from search import SearchConfig

    net = build_net(SMALL)
    agent = RLAgent(net=net, search=SearchConfig(batch_size=4), noise="none")
    ev = NetEvaluator(net, TABLE)
    assert ev.device.type == "cpu"
    net.to("meta")  # a device other than the CPU that needs no GPU
    assert ev.device.type == "meta"
    assert agent.evaluator_for(TABLE).device.type == "meta"


def test_cuda_devices_are_checked_and_made_repeatable(monkeypatch):
    """cuda:N past the GPUs torch sees is one line; on CUDA, cuDNN is held to deterministic
    float32 convolutions, and the CPU leaves torch's settings alone."""
    import pytest

    from learn.nets import check_device, repeatable_on
    from ninepool_ti.errors import ConfigError

    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    assert check_device("cuda:0", "train.device") == "cuda:0"
    with pytest.raises(ConfigError, match=r"cuda:5 but torch sees 1 CUDA device\(s\)"):
        check_device("cuda:5", "train.device")
    flags, matmul = torch.backends.cudnn, torch.backends.cuda.matmul
    names = ("deterministic", "benchmark", "allow_tf32")
    before = tuple(getattr(flags, n) for n in names)
    before_mm = matmul.allow_tf32
    try:
        matmul.allow_tf32 = True
        repeatable_on("cpu")
        assert tuple(getattr(flags, n) for n in names) == before and matmul.allow_tf32
        repeatable_on("cuda:0")
        assert tuple(getattr(flags, n) for n in names) == (True, False, False)
        assert matmul.allow_tf32 is False
    finally:  # torch's settings as they were, for the tests after this one
        for n, v in zip(names, before):
            setattr(flags, n, v)
        matmul.allow_tf32 = before_mm
