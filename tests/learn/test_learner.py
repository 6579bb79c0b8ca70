"""Learner: losses fall, targets bootstrap only where they should, target refresh, checkpoints."""

import os

import numpy as np
import pytest
import torch

from learn.learner import Learner, LearnerConfig, load_net, read_checkpoint
from learn.nets import build_net, default_micros
from learn.replay_buffer import Batch, ReplayBuffer, Transition
from ninepool_ti.game.features import features
from ninepool_ti.game.omega.geometry import macros_batch
from ninepool_ti.game.racks import random_layouts
from ninepool_ti.game.search_game import MICRO_HIGH, MICRO_LOW
from ninepool_ti.physics.table import make_table

TABLE = make_table("9ft")
TINY = dict(channels=(8, 8, 16, 16, 16, 16), dense=32)


def simple_batch(n=32, seed=0, terminal_every=2, empty_every=0):
    """n tuples from layouts of the cue ball and balls 1-3. Row i is terminal when
    i % terminal_every == 0; a live row's next state is its layout with the ball on pocketed
    (or, every ``empty_every`` rows, with no object ball left: no macros, no bootstrap)."""
    rng = np.random.default_rng(seed)
    balls = random_layouts(n, rng, TABLE, k=4)
    on = np.zeros((n, 10), bool)
    on[:, :4] = True
    om = macros_batch(balls, on, TABLE, max_per_state=4)
    # something visible to learn: the reward is the side of the table the cue ball is on
    reward = np.where(balls[:, 0, 1] > TABLE.l / 2, 1.0, -1.0)
    ts = []
    for i in range(n):
        m = om[i][0]
        nxt = on[i].copy()
        nxt[1] = False
        if empty_every and i % empty_every == 1:
            nxt[1:] = False
        d = default_micros([m])[0]
        side = 1.0 if balls[i, 0, 0] > TABLE.w / 2 else -1.0
        a = np.array([side, d[1], 5.0 * (m.kind != "direct"), 0, 0.2 * side])
        ts.append(
            Transition(
                balls=balls[i],
                on_table=on[i],
                macro=m,
                micro=a,
                reward=float(reward[i]),
                next_balls=balls[i],
                next_on_table=nxt,
                terminal=bool(i % terminal_every == 0),
                default_micro=d,
                game_id=i,
            )
        )
    return Batch.from_transitions(ts)


def params(net):
    return [p.detach().clone() for p in net.parameters()]


def same(a, b):
    return all(torch.equal(x, y) for x, y in zip(a, b))


def test_losses_fall_on_a_fixed_batch():
    torch.manual_seed(0)
    batch = simple_batch(32, seed=1, terminal_every=2)
    cfg = LearnerConfig(lr=3e-3, target_update=1000, max_next_macros=2)
    lrn = Learner(build_net(TINY), cfg, TABLE)
    hist = [lrn.step(batch) for _ in range(60)]
    assert set(hist[0]) == {
        "loss_total",
        "loss_q",
        "loss_pi",
        "loss_pi_raw",
        "q_mean",
        "target_mean",
    }
    first = hist[0]
    last = {k: np.mean([h[k] for h in hist[-5:]]) for k in first}
    # Q learns the reward (the cue ball's half of the table), not only its mean (which is
    # 0.125: a constant Q could only reach l_A ~ 0.98)
    assert first["loss_q"] > 0.9
    assert last["loss_q"] < 0.3 * first["loss_q"]
    with torch.no_grad():
        q, _ = lrn.net(lrn.planes(batch))
    assert np.mean(np.sign(q.numpy()) == batch.reward) >= 0.9
    assert last["loss_pi"] < 0.6 * first["loss_pi"]
    assert last["loss_pi_raw"] < 0.5 * first["loss_pi_raw"]
    assert hist[-1]["loss_total"] == pytest.approx(
        0.5 * (hist[-1]["loss_q"] + hist[-1]["loss_pi"]), rel=1e-5
    )
    assert lrn.steps == 60


def test_pi_loss_is_range_normalised():
    batch = simple_batch(8, seed=2)
    lrn = Learner(build_net(TINY), LearnerConfig(lr=0.0, target_update=0), TABLE)
    with torch.no_grad():
        _, pi = lrn.net(lrn.planes(batch), torch.from_numpy(batch.default_micro))
    a = np.clip(batch.micro, MICRO_LOW, MICRO_HIGH)
    diff = pi.numpy().astype(np.float64) - a
    out = lrn.step(batch)
    span = MICRO_HIGH - MICRO_LOW
    assert out["loss_pi"] == pytest.approx(np.mean(np.sum((diff / span) ** 2, 1)), rel=1e-5)
    assert out["loss_pi_raw"] == pytest.approx(np.mean(np.sum(diff**2, 1)), rel=1e-5)


def manual_targets(lrn, batch, net):
    """y by hand, one state at a time."""
    y = batch.reward.astype(np.float64).copy()
    for i in range(len(batch)):
        if batch.terminal[i]:
            continue
        b, o = batch.next_balls[i : i + 1], batch.next_on_table[i : i + 1]
        om = macros_batch(b, o, TABLE, max_per_state=lrn.cfg.max_next_macros)
        if not om[0]:
            continue
        x, _ = features(b, o, om, TABLE)
        with torch.no_grad():
            q = net.value(torch.from_numpy(x))
        y[i] += lrn.cfg.gamma * float(q.max())
    return y


def test_targets_bootstrap_only_from_live_states_with_macros():
    torch.manual_seed(3)
    batch = simple_batch(12, seed=3, terminal_every=3, empty_every=3)
    cfg = LearnerConfig(lr=1e-2, target_update=1000, max_next_macros=3)
    lrn = Learner(build_net(TINY), cfg, TABLE)
    with torch.no_grad():  # give Q values well away from 0
        for net in (lrn.net, lrn.target):
            net.q_head.weight.normal_(0, 0.3)
    for _ in range(2):  # the online net moves away from the target copy
        lrn.step(batch)
    y = lrn.compute_targets(batch).numpy()
    r = batch.reward
    term = batch.terminal
    no_macros = ~batch.next_on_table[:, 1:].any(1)
    assert term.any() and (no_macros & ~term).any() and (~term & ~no_macros).any()
    # terminal rows and live rows without a ball on: exactly r
    np.testing.assert_array_equal(y[term | no_macros], r[term | no_macros])
    # the others: r + gamma * max_A' Q_target(s', A'), by hand, and not from the online net
    want = manual_targets(lrn, batch, lrn.target)
    np.testing.assert_allclose(y, want, atol=1e-5)
    boot = ~term & ~no_macros
    assert np.all(np.abs(y[boot] - r[boot]) > 1e-3)
    online = manual_targets(lrn, batch, lrn.net)
    assert np.max(np.abs(online[boot] - want[boot])) > 1e-4
    # target_update = 0 bootstraps from the online net
    lrn0 = Learner(lrn.net, LearnerConfig(target_update=0, max_next_macros=3), TABLE)
    assert lrn0.target is None
    np.testing.assert_allclose(lrn0.compute_targets(batch).numpy(), online, atol=1e-5)


def _prior_best(lrn, balls, on_table, macros):
    from learn.nets import prior_q

    return float(prior_q(macros, lrn.net.cfg.q_prior_sigma_deg).max())


def _runout_value(lrn, balls, on_table, macros):
    from ninepool_ti.game.value import load_value, position_features

    p = load_value("runout").probability(position_features(balls, on_table, macros)[None])[0]
    return 2 * p - 1


@pytest.mark.parametrize(
    "bootstrap, next_value", [("prior", _prior_best), ("value", _runout_value)]
)
def test_a_fixed_bootstrap_values_s_prime_without_the_net(bootstrap, next_value):
    # "prior": max of the heuristic prior over Omega(s'); "value": 2 V(s') - 1 of the shipped
    # run-out value. Neither may see the net's Q.
    torch.manual_seed(3)
    batch = simple_batch(12, seed=3, terminal_every=3, empty_every=3)
    cfg = LearnerConfig(target_update=0, max_next_macros=3, bootstrap=bootstrap)
    lrn = Learner(build_net(TINY), cfg, TABLE)
    with torch.no_grad():  # Q well away from the prior: the targets must not see it
        lrn.net.q_head.weight.normal_(0, 0.3)
    y = lrn.compute_targets(batch).numpy()
    want = batch.reward.astype(np.float64).copy()
    for i in range(len(batch)):
        if batch.terminal[i]:
            continue
        b, o = batch.next_balls[i], batch.next_on_table[i]
        om = macros_batch(b[None], o[None], TABLE, max_per_state=3)[0]
        if om:
            want[i] += cfg.gamma * next_value(lrn, b, o, om)
    boot = ~batch.terminal & batch.next_on_table[:, 1:].any(1)
    assert boot.any()
    np.testing.assert_allclose(y, want, atol=1e-6)
    assert np.max(np.abs(y[boot] - manual_targets(lrn, batch, lrn.net)[boot])) > 1e-3


def test_a_bad_bootstrap_or_value_file_is_an_error(tmp_path):
    from ninepool_ti import ConfigError

    with pytest.raises(ValueError, match="bootstrap"):
        LearnerConfig(bootstrap="mc")
    with pytest.raises(ConfigError, match="no such"):
        Learner(build_net(TINY), LearnerConfig(bootstrap="value", value=str(tmp_path / "x")))


def test_target_net_refreshed_exactly_every_target_update_steps():
    torch.manual_seed(4)
    batch = simple_batch(8, seed=4, terminal_every=1)  # all terminal: fast steps
    lrn = Learner(build_net(TINY), LearnerConfig(lr=1e-2, target_update=3), TABLE)
    held = params(lrn.target)
    assert same(held, params(lrn.net))
    for k in range(1, 8):
        lrn.step(batch)
        now = params(lrn.target)
        if k % 3 == 0:
            assert same(now, params(lrn.net)), k
            assert not same(now, held), k
            held = now
        else:
            assert same(now, held), k
            assert not same(now, params(lrn.net)), k
    assert all(not p.requires_grad for p in lrn.target.parameters())


def test_checkpoint_round_trip_resumes_identically(tmp_path):
    torch.manual_seed(5)
    batch = simple_batch(8, seed=5, terminal_every=2)
    cfg = LearnerConfig(lr=1e-3, target_update=2, max_next_macros=2)
    a = Learner(build_net(TINY, policy_residual=True), cfg, TABLE)
    for _ in range(3):
        a.step(batch)
    rb = ReplayBuffer(10)
    rb.add_batch(batch.arrays)
    rng = np.random.default_rng(7)
    extra = {"replay": rb.state_dict(), "rng": rng.bit_generator.state, "games": 12}
    path = tmp_path / "ckpt.pt"
    a.save_checkpoint(path, extra)
    assert os.listdir(tmp_path) == ["ckpt.pt"]  # no temporary file left behind

    torch.manual_seed(99)  # a differently initialised learner
    b = Learner(build_net(TINY, policy_residual=True), cfg, TABLE)
    assert not same(params(a.net), params(b.net))
    got = b.load_checkpoint(path)
    assert b.steps == a.steps == 3
    assert same(params(a.net), params(b.net)) and same(params(a.target), params(b.target))
    sa, sb = a.opt.state_dict(), b.opt.state_dict()
    assert sa["param_groups"] == sb["param_groups"]
    for k in sa["state"]:
        for name, v in sa["state"][k].items():
            assert torch.equal(v, sb["state"][k][name])
    # the extra comes back: replay, RNG state, counters
    rb2 = ReplayBuffer(10)
    rb2.load_state_dict(got["replay"])
    np.testing.assert_array_equal(rb2.data["tuple_id"], rb.data["tuple_id"])
    assert got["games"] == 12
    r2 = np.random.default_rng()
    r2.bit_generator.state = got["rng"]
    assert r2.random() == rng.random()
    # a step after reloading equals a step without
    la, lb = a.step(batch), b.step(batch)
    assert la == lb
    assert same(params(a.net), params(b.net)) and same(params(a.target), params(b.target))
    # the stored net rebuilds on its own
    a.save_checkpoint(path, {})
    net = load_net(path)
    assert net.cfg == a.net.cfg and same(params(net), params(a.net))
    assert read_checkpoint(path)["learner"]["steps"] == 4


def test_state_dict_is_a_snapshot():
    batch = simple_batch(4, seed=6, terminal_every=1)
    lrn = Learner(build_net(TINY), LearnerConfig(lr=1e-2), TABLE)
    lrn.step(batch)
    sd = lrn.state_dict()
    before = params(lrn.net)
    lrn.step(batch)
    assert not same(before, params(lrn.net))
    lrn.load_state_dict(sd)
    assert same(before, params(lrn.net)) and lrn.steps == 1


def test_a_prior_q_bootstrap_net_gives_the_same_targets_without_its_trunk():
    torch.manual_seed(9)
    batch = simple_batch(12, seed=5, terminal_every=3)
    for form in ("clamp", "logit"):
        net = build_net(TINY, q_residual=True, q_residual_form=form)
        with torch.no_grad():
            net.q_head.weight.zero_()
            net.q_head.bias.zero_()
        lrn = Learner(net, LearnerConfig(target_update=0, max_next_macros=3), TABLE)
        assert lrn.net.q_is_prior()
        calls = []
        hook = lrn.net.convs[0].register_forward_hook(lambda *a, c=calls: c.append(1))
        y = lrn.compute_targets(batch).numpy()
        assert not calls  # no trunk pass for the bootstrap
        lrn.net.q_is_prior = lambda: False
        want = lrn.compute_targets(batch).numpy()
        hook.remove()
        assert calls
        np.testing.assert_array_equal(y, want)
        assert np.ptp(y[~batch.terminal]) > 1e-3  # the next states' values vary
