"""The run-out protocol: reproducible, well-formed, and it tells agents apart."""

import json

import numpy as np
import pytest

from ninepool_ti.agents import get_agent, names
from ninepool_ti.cli import main
from ninepool_ti.game.runout import evaluate, wilson


def test_wilson_interval():
    lo, hi = wilson(40, 100)
    assert lo == pytest.approx(0.3094, abs=1e-3) and hi == pytest.approx(0.4980, abs=1e-3)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0


def test_registry():
    assert {"random", "greedy"} <= set(names())
    from ninepool_ti import ConfigError

    with pytest.raises(ConfigError):
        get_agent("nobody")


def test_same_seed_same_games_and_greedy_beats_random():
    g1 = evaluate(get_agent("greedy"), games=6, seed=4, progress=False)
    g2 = evaluate(get_agent("greedy"), games=6, seed=4, progress=False)
    assert {k: v for k, v in g1.items() if k != "mean_decision_s"} == {
        k: v for k, v in g2.items() if k != "mean_decision_s"
    }
    assert sum(g1["consecutive_hist"]) == 6
    r = evaluate(get_agent("random"), games=6, seed=4, progress=False)
    mean = lambda s: np.dot(np.arange(10), s["consecutive_hist"]) / 6  # noqa: E731
    assert mean(g1) > mean(r) + 2
    assert g1["run_out_rate"] >= 0.5


def test_eval_cli_writes_json_and_png(tmp_path):
    out = tmp_path / "ev.json"
    code = main(
        ["eval", "--agent", "random", "--games", "3", "--seed", "1", "--json", str(out), "--quiet"]
    )
    assert code == 0
    d = json.loads(out.read_text())
    assert set(d) == {
        "agent",
        "games",
        "noise",
        "seed",
        "table",
        "run_out_rate",
        "run_out_ci95",
        "consecutive_hist",
        "shots",
        "truncated_shots",
        "mean_decision_s",
        "command",
    }
    assert d["truncated_shots"] == 0 and d["table"] == "9ft"
    assert (tmp_path / "ev.png").stat().st_size > 1000
    assert main(["eval", "--agent", "nobody", "--games", "1", "--quiet"]) == 2


def test_a_simulator_state_that_fails_validation_is_reported_as_our_bug(monkeypatch):
    import ninepool_ti.game.runout as E
    from ninepool_ti.agents import get_agent
    from ninepool_ti.errors import InputError

    real = E.play_shot

    def broken(*a, **kw):
        if "shot_index" not in kw:  # the break
            return real(*a, **kw)
        raise InputError("ball is off the cloth", 0, "balls.cue")

    monkeypatch.setattr(E, "play_shot", broken)
    with pytest.raises(RuntimeError, match=r"internal error in game 3 of seed 5, shot 0"):
        E.play_run(get_agent("greedy"), 3, 5)


def test_shots_stopped_at_the_event_cap_are_counted(monkeypatch):
    # Real caps are about one shot in a million: mark every other agent shot as stopped there.
    import ninepool_ti.game.runout as E
    from ninepool_ti.agents import get_agent

    real, seen = E.play_shot, []

    def capped(*a, **kw):
        nxt, rec = real(*a, **kw)
        if "shot_index" in kw:  # not the break
            seen.append(kw["shot_index"] % 2 == 0)
            rec.results.truncated[0] = seen[-1]
        return nxt, rec

    monkeypatch.setattr(E, "play_shot", capped)
    s = E.evaluate(get_agent("greedy"), games=4, seed=2, progress=False)
    assert s["shots"] == len(seen) and s["truncated_shots"] == sum(seen) >= 1


def test_mean_decision_s_leaves_out_the_kernels_compilation():
    """A player whose first decision waits 0.6 s on a first kernel launch (standing in for
    Taichi's compilation): the decision times leave that wait out."""
    import time

    from ninepool_ti.game.runout import play_run
    from ninepool_ti.physics import runtime

    class Compiling:
        name = "compiling"

        def __init__(self):
            self.inner, self.calls, self.own_s = get_agent("greedy"), 0, []

        def place(self, *a):
            return self.inner.place(*a)

        def decide(self, *a):
            self.calls += 1
            if self.calls == 1:  # only a first launch compiles
                with runtime.first_launch(("test-decision-kernel", id(self))):
                    time.sleep(0.6)
            t = time.perf_counter()
            out = self.inner.decide(*a)
            self.own_s.append(time.perf_counter() - t)
            return out

    # Compared with the inner player's own time, not a fixed bound, so that a loaded machine
    # (a slow greedy decision) cannot fail it; a wait left in would add 0.6 s.
    agent = Compiling()
    before = runtime.compile_seconds()
    r = play_run(agent, 0, 3)
    assert agent.calls == len(r.decision_s) >= 1
    assert runtime.compile_seconds() - before >= 0.6
    assert all(d < own + 0.3 for d, own in zip(r.decision_s, agent.own_s))
    other = Compiling()  # alive beside the first: its own first launch (key by id)
    s = evaluate(other, games=2, seed=3, progress=False)
    assert s["mean_decision_s"] < np.mean(other.own_s) + 0.3


def test_environment_breaks_are_the_protocols_break_drawn_from_the_key():
    """break_setups (the environment's resets): for each key, break_setup's break (a rack with
    the 1 at the apex and the 9 in the middle, the cue ball behind the head string, a stroke at
    the 1), the same for a key whatever else is in the batch, with break_setup's spreads."""
    from ninepool_ti.game.racks import rack_spots
    from ninepool_ti.game.runout import break_setups
    from ninepool_ti.physics import DEFAULT, make_table

    table = make_table("9ft")
    R = DEFAULT.ball.R
    keys = np.arange(20_000) * 7919 + 2**40
    balls, on, acts = break_setups(keys, table)
    assert balls.shape == (len(keys), 10, 2) and on.all() and acts.shape == (len(keys), 5)
    for part in (keys[:1], keys[5:9], keys[::-1]):  # the same break for a key, alone or not
        b, _, a = break_setups(part, table)
        rows = np.searchsorted(keys, part)
        assert np.array_equal(b, balls[rows]) and np.array_equal(a, acts[rows])
    spots = rack_spots(table, R)
    assert np.array_equal(balls[:, 1], np.broadcast_to(spots[0], (len(keys), 2)))
    assert np.array_equal(balls[:, 9], np.broadcast_to(spots[4], (len(keys), 2)))
    key_of = lambda p: tuple(np.round(p, 9))  # noqa: E731
    assert all(sorted(map(key_of, balls[i, 1:])) == sorted(map(key_of, spots)) for i in range(200))
    # Balls 2..8 land on each of their seven spots about equally often.
    others = [k for k in range(len(spots)) if k not in (0, 4)]
    for b in range(2, 9):
        at = [np.all(np.isclose(balls[:, b], spots[k]), axis=1).mean() for k in others]
        assert np.allclose(at, 1 / 7, atol=0.015), (b, at)
    cue = balls[:, 0]
    assert (cue[:, 0] >= 2 * R).all() and (cue[:, 0] <= table.w - 2 * R).all()
    assert (cue[:, 1] >= 2 * R).all() and (cue[:, 1] <= table.head_string).all()
    assert abs(cue[:, 0].mean() - table.w / 2) < 0.01
    v0 = acts[:, 0]
    assert (v0 >= 6.5).all() and (v0 <= 8.0).all() and abs(v0.mean() - 7.25) < 0.01
    d = balls[:, 1] - cue
    err = acts[:, 1] - np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    assert abs(err.mean()) < 0.02 and abs(err.std() - 0.5) < 0.02
    assert (acts[:, 2:] == 0).all()
    assert abs(cue[:, 1].mean() - (2 * R + table.head_string) / 2) < 0.005
    # A uniform shuffle of seven balls: 20,000 draws meet about 4,947 of the 5,040 orders.
    orders = {
        tuple(np.argmin(np.linalg.norm(balls[i, 2:9, None] - spots, axis=-1), 1))
        for i in range(len(keys))
    }
    assert 4_800 < len(orders) <= 5_040
    # The breaks' draws and the shots' noise hash with different seeds.
    from ninepool_ti.envs.core import NOISE_SEED
    from ninepool_ti.errors import InputError
    from ninepool_ti.game.runout import BREAK_SEED

    assert BREAK_SEED != NOISE_SEED
    for bad in ([1.5], [-1], [[1, 2]], ["a"]):
        with pytest.raises(InputError, match="episode keys"):
            break_setups(bad, table)
    assert break_setups([], table)[0].shape == (0, 10, 2)


def test_batched_break_outcomes_are_the_single_outcomes():
    """break_outcomes gives what break_outcome gives for each break, on real breaks and on the
    rare cases (the 9 dropped and spotted, the cue ball pocketed, a foul leaving it on)."""
    from ninepool_ti.game import rules
    from ninepool_ti.game.runout import break_outcome, break_outcomes, break_setups
    from ninepool_ti.game.state import GameState
    from ninepool_ti.physics import make_table, simulate_shots

    table = make_table("9ft")
    keys = [0, 1, 7, 2**40 + 3, 123456789]
    balls, on, acts = break_setups(keys, table)
    res = simulate_shots(balls, on, acts, table=table)
    final, left = np.array(res.final_xy), np.array(res.on_table)
    left[1, 9] = False  # the 9 dropped on this one
    left[2, 0] = False  # the cue ball in a pocket on this one
    verdicts = [rules.Verdict(legal=True, continues=True) for _ in keys]
    verdicts[3] = rules.Verdict(legal=False, foul="no rail", ball_in_hand=True)
    got = break_outcomes(final, left, [v.ball_in_hand for v in verdicts], table)
    for i in range(len(keys)):
        state = GameState(balls=balls[i].copy(), on_table=on[i].copy())
        want = break_outcome(state, final[i], left[i], verdicts[i], table)
        assert np.array_equal(got[1][i], want.on_table)
        assert np.array_equal(got[0][i][want.on_table], want.balls[want.on_table])
        assert got[2][i] == want.ball_in_hand
    assert got[1][1, 9] and not got[1][2, 0] and got[2][3] and not got[2][0]


def test_impossible_game_counts_and_seeds_are_one_error():
    """evaluate and play_run refuse what no game could be (no games, a negative seed, a
    fractional count) before any game, where they returned an inverted interval or numpy's
    error."""
    from ninepool_ti.errors import ConfigError
    from ninepool_ti.game import play_run

    agent = get_agent("random")
    for kw, message in [
        (dict(games=0), "games must be a whole number in \\[1"),
        (dict(games=-1), "games must be"),
        (dict(games=1.5), "games must be"),
        (dict(games=1, seed=-1), "seed must be a whole number in \\[0"),
        (dict(games=1, side_by_side=0), "side_by_side must be"),
    ]:
        with pytest.raises(ConfigError, match=message):
            evaluate(agent, progress=False, **kw)
    with pytest.raises(ConfigError, match="seed must be"):
        play_run(agent, 0, -1)
    with pytest.raises(ConfigError, match="max_shots must be"):
        play_run(agent, 0, 0, max_shots=0)
    assert play_run(agent, 0, 2**64 - 1).shots >= 1  # the largest seed plays
