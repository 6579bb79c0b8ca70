"""Result records of shot files: what they say, that they cost time linear in the shots, and
that running a file in several launches changes nothing."""

import dataclasses

import numpy as np
import pytest

from ninepool_ti import BALL_IDS, POCKET_IDS, make_table, simulate_shots
from ninepool_ti.game import random_actions, random_layouts
from ninepool_ti.io import shotfile
from ninepool_ti.io.shotfile import ShotBatch, result_records, run_shots, shot_summaries


def _batch(n, noise=None, seed=0, rng_seed=5):
    """n random shots, some with few balls (pockets and scratches happen)."""
    rng = np.random.default_rng(rng_seed)
    balls = random_layouts(n, rng)
    on = np.ones((n, 10), bool)
    on[: n // 2, 2:] = rng.random((n // 2, 8)) < 0.3
    acts = random_actions(n, rng)
    ids = [f"s{k}" for k in range(n)]
    raw = [{"id": i} for i in ids]
    return ShotBatch("9ft", ids, balls, on, acts, raw, noise, seed)


@pytest.fixture(scope="module")
def batch_and_results():
    b = _batch(400)
    return b, simulate_shots(b.balls, b.on_table, b.actions)


def test_each_summary_says_what_the_arrays_say(batch_and_results):
    _, res = batch_and_results
    summaries = shot_summaries(res)
    assert len(summaries) == len(res)
    seen_pots = 0
    for k, s in enumerate(summaries):
        fh = int(res.first_hit[k])
        assert s["first_ball_hit"] == (BALL_IDS[fh] if fh >= 0 else None)
        dropped = [b for b in range(10) if res.pocket[k, b] >= 0]
        by_time = sorted(dropped, key=lambda b: (res.pocket_time[k, b], b))
        assert [p["ball"] for p in s["pocketed"]] == [BALL_IDS[b] for b in by_time]
        for p in s["pocketed"]:
            b = BALL_IDS.index(p["ball"])
            assert p["pocket"] == POCKET_IDS[res.pocket[k, b]]
            assert p["t"] == pytest.approx(res.pocket_time[k, b], abs=1e-6)
        seen_pots += len(dropped)
        assert set(s["final"]) == {BALL_IDS[b] for b in range(10) if res.on_table[k, b]}
        for name, xy in s["final"].items():
            np.testing.assert_allclose(xy, res.final_xy[k, BALL_IDS.index(name)], atol=1e-6)
        hits = {BALL_IDS[b]: int(h) for b, h in enumerate(res.cushion_hits[k]) if h > 0}
        assert s["cushion_hits"] == hits
        assert s["object_balls_to_rail"] == sum(name != "cue" for name in hits)
        assert s["rail_after_first_contact"] == bool((res.rail_after_contact[k] > 0).any())
        assert s["n_events"] == int(res.n_events[k])
        assert s["t_total"] == pytest.approx(res.t_total[k], abs=1e-6)
    assert seen_pots > 20  # the batch exercises the pocket lists


def test_one_shot_summary_is_its_row_of_the_batch(batch_and_results):
    _, res = batch_and_results
    rows = shot_summaries(res)
    for k in (0, 7, 399):
        assert shotfile.shot_summary(res, k) == rows[k]


class Counted(np.ndarray):
    """An array that adds the size of every array a numpy function or ufunc reads from it to
    ``Counted.work`` (its results are plain arrays, so each whole-array pass counts once)."""

    work = 0

    @staticmethod
    def _plain(x):
        return x.view(np.ndarray) if isinstance(x, Counted) else x

    def __array_ufunc__(self, ufunc, method, *inputs, **kw):
        Counted.work += sum(x.size for x in inputs if isinstance(x, Counted))
        return getattr(ufunc, method)(*map(self._plain, inputs), **kw)

    def __array_function__(self, func, types, args, kwargs):
        flat = [a for arg in args for a in (arg if isinstance(arg, (list, tuple)) else [arg])]
        Counted.work += sum(a.size for a in flat if isinstance(a, Counted))
        args = tuple(
            type(a)(map(self._plain, a)) if isinstance(a, (list, tuple)) else self._plain(a)
            for a in args
        )
        return func(*args, **kwargs)


def _counted(res):
    arrays = {
        f.name: getattr(res, f.name).view(Counted)
        for f in dataclasses.fields(res)
        if isinstance(getattr(res, f.name), np.ndarray)
    }
    return dataclasses.replace(res, **arrays)


def test_records_read_each_result_array_a_bounded_number_of_times(batch_and_results):
    """Linear, not quadratic: doubling the shots at most doubles the array work. Each shot
    recomputing a whole-batch property (``res.object_balls_to_rail``) makes it 4x."""
    b, res = batch_and_results
    work = []
    for n in (100, 200, 400):
        sub = _counted(shotfile._take(res, np.arange(n)))
        Counted.work = 0
        records = result_records(b, sub)
        assert len(records) == n
        work.append(Counted.work)
    assert work[0] > 0  # the counter sees the arrays
    assert work[1] <= 2.1 * work[0] and work[2] <= 2.1 * work[1]
    # The quadratic pattern, for scale: one whole-batch property per shot.
    sub = _counted(shotfile._take(res, np.arange(200)))
    Counted.work = 0
    for k in range(200):
        sub.object_balls_to_rail[k]
    assert Counted.work > 10 * work[1]


@pytest.mark.parametrize("noise", [None, "fastfiz"])
def test_several_launches_give_the_results_of_one(monkeypatch, noise):
    b = _batch(23, noise=noise, seed=3)
    table = make_table("9ft")
    whole = run_shots(b, table)
    expected = result_records(b, whole, shotfile.verdicts(b, whole))
    monkeypatch.setattr(shotfile, "CHUNK", 5)
    assert shotfile.simulate_file(b, table, judge=True) == expected
    if noise:
        assert "action_played" in expected[0]
        assert not np.allclose(whole.actions, b.actions)


def test_traced_launches_keep_the_shot_order(monkeypatch):
    b = _batch(7, noise="fastfiz", seed=1)
    table = make_table("9ft")
    whole = run_shots(b, table, trace=True)
    expected = result_records(b, whole, None, 0.05)
    monkeypatch.setattr(shotfile, "TRACE_CHUNK", 3)
    assert shotfile.simulate_file(b, table, trace_step=0.05) == expected


def test_a_noisy_shot_draws_by_its_place_in_the_file():
    """Shot k draws from (seed, k): alone or with the others, the same action is played."""
    b = _batch(6, noise="fastfiz", seed=9)
    table = make_table("9ft")
    whole = run_shots(b, table)
    for k in (0, 4):
        alone = run_shots(b, table, [k])
        np.testing.assert_array_equal(alone.actions[0], whole.actions[k])
        np.testing.assert_array_equal(alone.final_xy[0], whole.final_xy[k])


def test_the_progress_bar_goes_to_stderr_and_only_when_asked(capsys, monkeypatch):
    b = _batch(12)
    table = make_table("9ft")
    monkeypatch.setattr(shotfile, "CHUNK", 5)
    quiet = shotfile.simulate_file(b, table)
    assert capsys.readouterr() == ("", "")
    assert shotfile.simulate_file(b, table, progress=True) == quiet
    out, err = capsys.readouterr()
    assert out == "" and "simulate" in err and "/12" in err


def test_a_cue_ball_id_other_than_the_cue_is_refused_not_ignored():
    """pooltool's action key cue_ball_id is taken as "cue" only: any other value (which in
    pooltool would strike another ball) is an error naming the field, not a shot of the cue
    ball without a word."""
    from ninepool_ti.errors import InputError

    def doc(cue_ball_id):
        act = {"V0": 1.5, "phi": 74.5}
        if cue_ball_id is not None:
            act["cue_ball_id"] = cue_ball_id
        balls = {"cue": [0.81, 0.93], "1": [0.96, 1.47]}
        return {"shots": [{"id": "s1", "balls": balls, "action": act}]}

    plain = shotfile.parse_shots(doc(None))
    named = shotfile.parse_shots(doc("cue"))
    np.testing.assert_array_equal(plain.actions, named.actions)
    for bad in ("1", 1, [1, 2], "Cue"):
        with pytest.raises(InputError, match="field 'action.cue_ball_id': must be \"cue\""):
            shotfile.parse_shots(doc(bad))
