"""The run-out value V(s) (``ninepool_ti.game.value``): its features, the fit, the model file,
the evaluator that puts it into the search, the planners' ``value`` option and
``ninepool fit-value``."""

import json

import numpy as np
import pytest

from ninepool_ti import ConfigError, make_table
from ninepool_ti.agents import make_agent
from ninepool_ti.cli import main
from ninepool_ti.errors import InputError
from ninepool_ti.game import HeuristicEvaluator, heuristic_q, play_run, play_runs, value
from ninepool_ti.game.omega import MacroSet, macros_batch
from ninepool_ti.game.omega.macro import KERNEL_KINDS, kind_codes
from ninepool_ti.game.runout import random_break
from ninepool_ti.game.search_game import NineBall, NineState

T = make_table("9ft")
F = {name: i for i, name in enumerate(value.FEATURES)}


def _states(n, seed=1):
    out = []
    for g in range(n):
        s, _ = random_break(np.random.default_rng([seed, g]), T)
        out.append(NineState(np.asarray(s.balls, float), np.asarray(s.on_table, bool)))
    return out


def test_kind_codes_of_a_lazy_set_before_and_after_its_macros_are_built():
    states = _states(30)
    balls = np.array([s.balls for s in states])
    on = np.array([s.on_table for s in states])
    lazy = [m for m in macros_batch(balls, on, T, max_per_state=8, lazy=True) if len(m)]
    assert sum(isinstance(m, MacroSet) for m in lazy) >= 20
    for ms in lazy:  # a MacroSet's read from the candidate rows, nothing built yet
        codes = kind_codes(ms).tolist()
        assert not isinstance(ms, MacroSet) or ms._items is None
        assert codes == _codes(ms)
    lazy = [m for m in macros_batch(balls, on, T, max_per_state=8, lazy=True) if len(m)]
    for ms in lazy:
        list(ms)  # built: read from the built columns
    assert all(kind_codes(ms).tolist() == _codes(ms) for ms in lazy)
    kinds = [k for ms in lazy for k in kind_codes(ms).tolist()]
    assert set(kinds) >= {0, 1, 2}  # directs, banks and kicks among them
    safety = dataclass_copy(list(lazy[0])[0], kind="safe")
    assert kind_codes([safety]).tolist() == [len(KERNEL_KINDS)]


def _codes(macros):
    other = len(KERNEL_KINDS)
    return [KERNEL_KINDS.index(m.kind) if m.kind in KERNEL_KINDS else other for m in macros]


def dataclass_copy(m, **change):
    import dataclasses

    return dataclasses.replace(m, **change)


def test_features_of_hand_made_positions():
    balls = np.zeros((10, 2))
    on = np.zeros(10, bool)
    on[[0, 9]] = True
    balls[0], balls[9] = (0.5, 0.5), (0.5, 1.5)
    game = NineBall(T)
    ms = game.macros(NineState(balls, on))
    f = value.position_features(balls, on, ms)
    assert f.shape == (len(value.FEATURES),)
    q = np.sort(heuristic_q(ms, value.SIGMA_DEG))[::-1]
    assert f[F["bias"]] == 1.0 and f[F["nine_alone"]] == 1.0
    assert f[F["balls_left"]] == pytest.approx(1 / 9)
    assert f[F["cue_to_ball_on"]] == pytest.approx(1.0)
    assert f[F["p_best"]] == pytest.approx((q[0] + 1) / 2)
    assert f[F["macros"]] == pytest.approx(len(ms) / 8)
    assert f[F["closest_pair"]] == 0.5 and f[F["close_pairs"]] == 0.0
    # Two more balls, one touching the 9: a close pair, the ball on is now the 2.
    on[[2, 5]] = True
    balls[2], balls[5] = (1.0, 0.3), (0.5 + 0.06, 1.5)
    ms = game.macros(NineState(balls, on))
    f = value.position_features(balls, on, ms)
    assert f[F["nine_alone"]] == 0.0 and f[F["balls_left"]] == pytest.approx(3 / 9)
    assert f[F["cue_to_ball_on"]] == pytest.approx(np.hypot(0.5, 0.2))
    assert f[F["closest_pair"]] == pytest.approx(0.06) and f[F["close_pairs"]] == 0.25
    directs = sum(m.kind == "direct" for m in ms)
    assert f[F["directs"]] == pytest.approx(directs / 8)


def test_the_batch_features_are_each_positions_own():
    states = _states(40, seed=2)
    game = NineBall(T)
    macros = [game.macros(s) for s in states]
    batch = value.features_batch([s.balls for s in states], [s.on_table for s in states], macros)
    singles = [value.position_features(s.balls, s.on_table, m) for s, m in zip(states, macros)]
    assert np.array_equal(batch, np.array(singles))
    assert len(np.unique(batch[:, F["p_best"]])) > 10  # the positions differ
    assert value.features_batch([], [], []).shape == (0, len(value.FEATURES))


def test_fit_recovers_a_known_logistic_model():
    rng = np.random.default_rng(0)
    X = np.column_stack([np.ones(40_000), rng.normal(size=(40_000, 3))])
    w_true = np.array([-0.5, 1.5, -1.0, 0.0])
    y = (rng.random(40_000) < 1 / (1 + np.exp(-X @ w_true))).astype(float)
    w = value.fit(X, y, l2=0.0)
    assert np.abs(w - w_true).max() < 0.06
    with pytest.raises(InputError):
        value.fit(X, y[:-1])


def test_a_model_file_round_trips_and_bad_files_are_one_line(tmp_path):
    w = np.linspace(-1, 1, len(value.FEATURES))
    path = tmp_path / "v.json"
    value.RunOutValue(w, {"games": 3}).save(str(path))
    back = value.load_value(str(path))
    assert np.array_equal(back.weights, w) and back.provenance == {"games": 3}
    assert not list(tmp_path.glob("*.tmp"))
    assert value.load_value("none") is None and value.load_value("") is None
    with pytest.raises(ConfigError, match="no such run-out value file"):
        value.load_value(str(tmp_path / "missing.json"))
    record = json.loads(path.read_text())
    record["features"] = record["features"][:-1]
    (tmp_path / "old.json").write_text(json.dumps(record))
    with pytest.raises(ConfigError, match="not a run-out value of these features"):
        value.load_value(str(tmp_path / "old.json"))
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ConfigError, match="cannot read"):
        value.load_value(str(tmp_path / "bad.json"))
    with pytest.raises(ConfigError, match="weights"):
        value.RunOutValue(w[:-1])


def test_the_shipped_model_says_where_it_came_from():
    v = value.load_value("runout")
    p = v.provenance
    assert p["noise"] == "fastfiz" and p["games"] >= 1000 and p["positions"] > p["games"]
    # Rounds of policy iteration: each model was fitted to games searched with the one before,
    # kept whole in its provenance, back to a round of plain mcts; every round on its own seed.
    rounds, r = [p], p
    while "searched_with_value" in r:
        earlier = value.RunOutValue(
            **{k: v for k, v in r["searched_with_value"].items() if k != "features"}
        )
        r = earlier.provenance
        rounds.append(r)
    assert len(rounds) == 3 and rounds[-1]["agent"] == "mcts"
    assert len({r["seed"] for r in rounds}) == 3
    # It means something: positions with fewer balls left and an easy shot are worth more.
    lo, hi = np.zeros(len(value.FEATURES)), np.zeros(len(value.FEATURES))
    for f in (lo, hi):
        f[F["bias"]] = 1.0
    lo[F["balls_left"]], lo[F["p_best"]] = 8 / 9, 0.2
    hi[F["balls_left"]], hi[F["p_best"]] = 2 / 9, 0.9
    for f in (lo, hi):
        f[F["balls_left_sq"]] = f[F["balls_left"]] ** 2
        f[F["p_best_x_balls_left"]] = f[F["p_best"]] * f[F["balls_left"]]
    p_lo, p_hi = v.probability(np.stack([lo, hi]))
    assert p_hi > p_lo + 0.3


def test_the_evaluator_shifts_each_state_to_its_value_and_keeps_the_order():
    states = _states(12, seed=4)
    game = NineBall(T)
    macros = [game.macros(s) for s in states]
    base = HeuristicEvaluator(0.3)
    v = value.load_value("runout")
    ev = value.ValueEvaluator(base, v)
    got = ev.q(states, macros)
    want = base.q(states, macros)
    for s, ms, g, b in zip(states, macros, got, want):
        f = value.position_features(s.balls, s.on_table, ms)
        assert g.max() == pytest.approx(2 * v.probability(f[None])[0] - 1)
        assert np.allclose(g - b, g.max() - b.max())  # one shift per state: same order
    assert ev.policy(states[0], macros[0]).tolist() == base.policy(states[0], macros[0]).tolist()
    assert ev.q([], []) == []


def test_the_evaluators_best_q_is_its_max_q_without_the_base():
    """The search's next states ask ``best_q``: exactly each state's max of ``q`` (so the
    search decides the same either way), 0 for a state without macros, and the base (a net,
    say) is not called."""
    states = _states(12, seed=5)
    game = NineBall(T)
    macros = [game.macros(s) for s in states]
    macros[3] = []

    class Counting(HeuristicEvaluator):
        calls = 0

        def q(self, states, macros_per_state):
            Counting.calls += 1
            return super().q(states, macros_per_state)

    ev = value.ValueEvaluator(Counting(0.3), value.load_value("runout"))
    best = ev.best_q(states, macros)
    assert Counting.calls == 0
    full = ev.q(states, macros)
    assert best[3] == 0.0 and len(full[3]) == 0
    assert [b for i, b in enumerate(best) if i != 3] == [
        q.max() for i, q in enumerate(full) if i != 3
    ]
    assert -1.0 < min(best) and max(best) < 1.0


def test_the_value_option_changes_the_search_and_plays_side_by_side():
    plain = make_agent("mcts:max_steps=40", noise="fastfiz")
    valued = make_agent("mcts:max_steps=40,value=runout", noise="fastfiz")
    assert plain.value is None and valued.value is not None
    assert valued.search_evaluator(T) is valued.search_evaluator(T)  # one wrapper: merged calls
    one = [play_run(valued, g, 3, "fastfiz", T) for g in range(6)]
    side = play_runs(valued, range(6), 3, "fastfiz", T, side_by_side=3)
    assert [(r.run_out, r.pocketed, r.shots) for r in one] == [
        (r.run_out, r.pocketed, r.shots) for r in side
    ]
    # The value changes what the search chooses (the same positions, the same seeds).
    states = [random_break(np.random.default_rng([9, g]), T)[0] for g in range(40)]
    states = [x for x in states if x.on_table[0] and x.ball_on > 0][:12]
    differ = sum(
        not np.array_equal(
            plain.decide(x, T, np.random.default_rng(0)).action,
            valued.decide(x, T, np.random.default_rng(0)).action,
        )
        for x in states
    )
    assert differ >= 1


def test_rl_from_a_file_searches_with_the_shipped_value_unless_told():
    from learn.agent import RLAgent
    from learn.nets import SMALL, build_net

    shipped = value.load_value("runout").weights
    assert np.array_equal(make_agent("rl", noise="fastfiz").value.weights, shipped)
    assert make_agent("rl:value=none", noise="fastfiz").value is None
    assert make_agent("rl", noise="none").value is None  # fitted under noise: not used without
    # Given a net (self-play, a training run's own evaluation): none unless asked.
    net = build_net(SMALL, q_residual=True, policy_residual=True)
    assert RLAgent(net=net, noise="fastfiz").value is None
    assert RLAgent(net=net, noise="fastfiz", value="runout").value is not None


def test_a_bad_value_option_is_one_line():
    with pytest.raises(ConfigError, match="no such run-out value file"):
        make_agent("mcts:value=nope.json", noise="fastfiz")
    with pytest.raises(ConfigError, match="'value'"):
        make_agent("mcts:value=3", noise="fastfiz")


def test_fit_value_writes_a_model_that_eval_searches_with(tmp_path, capsys):
    out = tmp_path / "models" / "v.json"
    # Without halving, as these 16 games were chosen: they include run-outs, which the fit
    # needs (another player's 16 games of this seed might not).
    args = ["fit-value", "--agent", "mcts:max_steps=40,robust_halving=0", "--games", "16"]
    args += ["--seed", "3"]
    assert main([*args, "--out", str(out), "--quiet"]) == 0
    line = capsys.readouterr().out
    assert "positions" in line and str(out) in line
    v = value.load_value(str(out))
    p = v.provenance
    assert (p["games"], p["seed"], p["noise"]) == (16, 3, "fastfiz")
    assert p["positions"] >= 16 and 0 < p["positions_that_ran_out"] < 1
    spec = f"mcts:max_steps=40,robust_halving=0,value={out}"
    js = tmp_path / "e.json"
    assert main(["eval", "--agent", spec, "--games", "2", "--quiet", "--json", str(js)]) == 0
    assert json.loads(js.read_text())["games"] == 2
    # A second round, fitted to the games of the player that searched with the first: the
    # first model is kept whole in the second's provenance.
    second = tmp_path / "v2.json"
    args = ["fit-value", "--agent", spec, "--games", "16", "--seed", "4", "--quiet"]
    assert main([*args, "--out", str(second)]) == 0
    kept = value.load_value(str(second)).provenance["searched_with_value"]
    assert kept == json.loads(out.read_text())


@pytest.mark.parametrize("outcome", [0.0, 1.0])
def test_fit_value_refuses_games_of_one_outcome(tmp_path, capsys, monkeypatch, outcome):
    def one_outcome(agent, games, *args, **kw):
        X = np.zeros((5, len(value.FEATURES)))
        return X, np.full(5, outcome), np.arange(5), []

    monkeypatch.setattr(value, "collect", one_outcome)
    out = tmp_path / "v.json"
    assert main(["fit-value", "--games", "5", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "one outcome" in err and len(err.splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize(
    "extra,says",
    [
        (["--out", "OUT/v.txt"], "--out"),
        (["--out", "OUT/v.json", "--games", "0"], "--games"),
        (["--out", "OUT/v.json", "--noise", "loud"], "noise"),
        (["--out", "OUT/v.json", "--agent", "mcts:value=missing.json"], "missing.json"),
    ],
)
def test_fit_value_refuses_bad_input_in_one_line(tmp_path, capsys, extra, says):
    args = [a.replace("OUT", str(tmp_path)) for a in ["fit-value", *extra, "--quiet"]]
    try:
        code = main(args)
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and says in err and len(err.splitlines()) == 1
    assert not list(tmp_path.iterdir())
