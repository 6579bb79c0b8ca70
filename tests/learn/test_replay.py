"""ReplayBuffer: only the latest tuples, sampling, state round trip; macro records."""

import numpy as np
import pytest

from learn.replay_buffer import (
    FIELDS,
    Batch,
    ReplayBuffer,
    Transition,
    macro_to_record,
    record_to_macro,
)
from ninepool_ti.game.features import features
from ninepool_ti.game.omega import KINDS, Macro, macros_batch, safe_macros
from ninepool_ti.game.racks import random_layouts
from ninepool_ti.game.rules import ball_on
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.table import make_table

TABLE = make_table("9ft")
R = DEFAULT.ball.R


def some_macros(n_states=6, seed=0):
    rng = np.random.default_rng(seed)
    balls = random_layouts(n_states, rng)
    on = np.ones((n_states, 10), bool)
    on[:, 5:] = rng.random((n_states, 5)) < 0.5
    om = macros_batch(balls, on, TABLE)
    for s, ms in enumerate(om):  # safe hits appear only where nothing else does: add them
        ms += safe_macros(balls[s], on[s], int(ball_on(on[s])), TABLE, R)
    return balls, on, om


def make_transitions(n, start=0, seed=0):
    """n transitions whose every field encodes its number i = start .. start + n - 1."""
    balls, on, om = some_macros(2, seed)
    out = []
    for i in range(start, start + n):
        s = i % 2
        out.append(
            Transition(
                balls=balls[s] + 1e-3 * i,
                on_table=on[s],
                macro=om[s][i % len(om[s])],
                micro=np.full(5, 0.01 * i),
                reward=float(i),
                next_balls=balls[1 - s],
                next_on_table=on[1 - s],
                terminal=bool(i % 3 == 0),
                default_micro=np.full(5, -0.01 * i),
                game_id=i // 4,
            )
        )
    return out


def test_macro_record_round_trip_all_kinds():
    balls, on, om = some_macros(8)
    ms = [m for ms in om for m in ms]
    # Omega(s) never makes sweep macros (ninepool_ti.game.omega.sweep does, by simulation): add one.
    ms.append(Macro("sweep", -1, 123.25, 0.0, 0.0, 0.0, 917.0, balls[0][0, None], 1, speed=3.5))
    assert {m.kind for m in ms} >= set(KINDS)
    for m in ms:
        rec = macro_to_record(m)
        assert rec["path"].shape == (6, 2) and rec["path"].dtype == np.float32
        assert np.all(rec["path"][len(m.path) :] == 0)
        back = record_to_macro(rec)
        assert isinstance(back, Macro)
        assert (back.kind, back.pocket, back.target, back.via) == (
            m.kind,
            m.pocket,
            m.target,
            m.via,
        )
        assert back.phi == m.phi  # float64 kept
        for k in ("cut", "d_cue", "d_obj", "difficulty", "speed"):
            assert getattr(back, k) == pytest.approx(getattr(m, k), rel=1e-6, abs=1e-6)
        assert back.path.shape == m.path.shape
        np.testing.assert_allclose(back.path, m.path, atol=1e-6)
        assert back.name == m.name
    # the rebuilt macros draw the same aiming-path planes
    x0, _ = features(balls, on, om, TABLE)
    x1, _ = features(balls, on, [[record_to_macro(macro_to_record(m)) for m in l] for l in om])
    np.testing.assert_array_equal(x1, x0)


def test_macro_record_rejects_bad_macros():
    m = Macro("direct", 0, 0.0, 0.0, 1.0, 1.0, 1.0, np.zeros((7, 2)), 1)
    with pytest.raises(ValueError):
        macro_to_record(m)
    with pytest.raises(ValueError):
        macro_to_record(Macro("warp", 0, 0.0, 0.0, 1.0, 1.0, 1.0, np.zeros((2, 2)), 1))
    rec = macro_to_record(Macro("kick", 2, 0, 0, 1, 1, 1, np.zeros((3, 2)), 1))
    assert KINDS[rec["kind"]] == "kick" and rec["n_points"] == 3


def test_capacity_keeps_only_the_latest():
    rb = ReplayBuffer(5)
    assert len(rb) == 0
    ids = rb.add(make_transitions(3))
    assert list(ids) == [0, 1, 2] and len(rb) == 3
    rb.add(make_transitions(4, start=3))
    rb.add(make_transitions(5, start=7))
    assert rb.total_added == 12 and len(rb) == 5
    assert sorted(rb.data["tuple_id"]) == [7, 8, 9, 10, 11]
    # each kept row is the tuple of its id (fields encode the id)
    np.testing.assert_array_equal(rb.data["reward"], rb.data["tuple_id"].astype(np.float32))
    np.testing.assert_array_equal(rb.data["game_id"], rb.data["tuple_id"] // 4)
    assert list(rb.latest(3).tuple_id) == [9, 10, 11]
    # one batch larger than the capacity: only its last 5 survive
    ids = rb.add(make_transitions(8, start=12))
    assert list(ids) == list(range(12, 20))
    assert sorted(rb.data["tuple_id"]) == [15, 16, 17, 18, 19]
    np.testing.assert_array_equal(rb.data["reward"], rb.data["tuple_id"].astype(np.float32))


def test_sampling_returns_only_stored_tuples():
    rb = ReplayBuffer(16)
    rb.add(make_transitions(40))
    rng = np.random.default_rng(0)
    b = rb.sample(200, rng)
    assert isinstance(b, Batch) and len(b) == 200
    assert set(b.tuple_id) <= set(range(24, 40))
    assert len(set(b.tuple_id)) > 10  # spread over the stored tuples
    np.testing.assert_array_equal(b.reward, b.tuple_id.astype(np.float32))
    np.testing.assert_allclose(b.micro, 0.01 * b.tuple_id[:, None] * np.ones(5), rtol=1e-6)
    np.testing.assert_array_equal(b.terminal, b.tuple_id % 3 == 0)
    for k, (dtype, shape) in FIELDS.items():
        assert getattr(b, k).shape == (200, *shape) and getattr(b, k).dtype == dtype
    b2 = rb.sample(16, rng, replace=False)
    assert sorted(b2.tuple_id) == list(range(24, 40))
    # the macros come back as Macro objects matching the ones added
    added = make_transitions(40)
    for i, m in zip(b.tuple_id[:10], b.macros()[:10]):
        assert m.name == added[i].macro.name and m.phi == added[i].macro.phi
    with pytest.raises(ValueError):
        ReplayBuffer(3).sample(1, rng)


def test_state_dict_round_trip_through_npz(tmp_path):
    rb = ReplayBuffer(7)
    rb.add(make_transitions(10))
    d = rb.state_dict()
    assert all(isinstance(v, np.ndarray) for v in d.values())
    np.savez(tmp_path / "replay.npz", **d)
    with np.load(tmp_path / "replay.npz") as f:
        loaded = {k: f[k] for k in f.files}
    rb2 = ReplayBuffer(7)
    rb2.load_state_dict(loaded)
    assert len(rb2) == len(rb) == 7 and rb2.total_added == 10
    for k in FIELDS:
        np.testing.assert_array_equal(rb2.data[k], rb.data[k])
    # a replay saved before the "speed" field loads, with speed 0
    old = ReplayBuffer(7)
    old.load_state_dict({k: v for k, v in d.items() if k != "speed"})
    assert len(old) == 7 and not old.data["speed"].any()
    # both go on identically
    new = make_transitions(3, start=10)
    assert list(rb.add(new)) == list(rb2.add(new)) == [10, 11, 12]
    for k in FIELDS:
        np.testing.assert_array_equal(rb2.data[k], rb.data[k])
    # a smaller buffer keeps the latest, a larger one keeps them all
    small = ReplayBuffer(3)
    small.load_state_dict(rb.state_dict())
    assert sorted(small.data["tuple_id"]) == [10, 11, 12]
    big = ReplayBuffer(50)
    big.load_state_dict(rb.state_dict())
    assert len(big) == 7 and list(big.latest(50).tuple_id) == list(range(6, 13))
    assert list(big.add(make_transitions(1, start=13))) == [13] and len(big) == 8


def test_add_batch_defaults_and_shape_checks():
    rb = ReplayBuffer(4)
    arrays = Batch.from_transitions(make_transitions(2)).arrays
    part = {k: v for k, v in arrays.items() if k not in ("default_micro", "game_id", "tuple_id")}
    rb.add_batch(part)
    assert np.all(rb.data["game_id"][:2] == -1) and np.all(rb.data["default_micro"] == 0)
    bad = dict(part, reward=np.zeros(3, np.float32))
    with pytest.raises(ValueError):
        rb.add_batch(bad)
