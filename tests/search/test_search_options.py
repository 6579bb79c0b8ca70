"""The options beyond the paper: robust re-ranking, the anytime rule and depth-2 search."""

import math
from dataclasses import replace

import numpy as np
import pytest
from search_testkit import ONE_DIM, CountingEvaluator, SequenceGame

from search import MicroSpace, SearchConfig, plan
from search.tree import NOT_A_TRIAL, ROOT

# --- robust ---------------------------------------------------------------------------

CLIFF = 0.8  # a shot longer than this falls off the cliff
EXEC_SD = 0.1  # execution noise of simulate_noisy


class CliffGame:
    """One macro, micro x in [0, 1]: reward x if the shot stays short of the cliff, else -1.

    ``simulate`` is noise-free, so its best trials sit right at the edge; under execution
    noise those fall off half the time, and the robust choice is a shorter shot.
    """

    micro_space = MicroSpace(low=np.array([0.0]), high=np.array([1.0]), sigma=np.array([0.15]))

    def __init__(self):
        self.noisy_rows = []

    def macros(self, state):
        return ("shot",)

    @staticmethod
    def _score(x):
        return np.where(x <= CLIFF, x, -1.0)

    def simulate(self, state, macro, micros):
        x = micros[:, 0]
        return [("end", float(v)) for v in x], self._score(x), np.ones(len(x), dtype=bool)

    def simulate_noisy(self, state, macro, micros, seed):
        self.noisy_rows.append(len(micros))
        x = micros[:, 0] + EXEC_SD * np.random.default_rng(seed).standard_normal(len(micros))
        return [("end", float(v)) for v in x], self._score(x), np.ones(len(x), dtype=bool)


def expected_cliff_value(x):
    """E[reward] of aiming at x under N(0, EXEC_SD^2) execution noise, in closed form."""
    z = (CLIFF - x) / EXEC_SD
    cdf = 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))
    pdf = math.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)
    return x * cdf - EXEC_SD * pdf - (1.0 - cdf)


def test_robust_prefers_a_safer_micro_with_a_higher_true_value():
    evaluator = CountingEvaluator(means={"shot": [0.6]})
    plain = plan(CliffGame(), evaluator, "s0", SearchConfig(), rng=4)
    game = CliffGame()
    robust = plan(game, evaluator, "s0", SearchConfig(robust=100, robust_candidates=64), rng=4)
    # Same search (the robust draws come from their own stream), different final pick.
    assert robust.num_trials == plain.num_trials
    np.testing.assert_array_equal(robust.trials.micro, plain.trials.micro)
    assert plain.micro[0] > CLIFF - 0.02  # the noise-free max hugs the edge
    assert robust.micro[0] < plain.micro[0] - 0.05
    assert expected_cliff_value(robust.micro[0]) > expected_cliff_value(plain.micro[0]) + 0.3
    # The record: 64 best children of A*, one noisy call of C * M rows, the mean picked.
    assert game.noisy_rows == [64 * 100] and robust.stats.noisy_simulate_calls == 1
    kids = robust.tree.children_of(int(robust.tree.subs_of(ROOT)[0]))
    top = kids[np.argsort(-robust.tree.child_value[kids], kind="stable")[:64]]
    np.testing.assert_array_equal(robust.robust_children, top)
    assert robust.child in robust.robust_children
    assert robust.value == robust.robust_values.max()
    assert robust.robust_values.shape == (64,)
    # The replays behind the means: M rows per candidate, in candidate order.
    rep = robust.robust_replays
    np.testing.assert_array_equal(rep.candidate, np.repeat(np.arange(64), 100))
    assert len(rep.next_state) == 64 * 100
    means = np.array([rep.value[rep.candidate == c].mean() for c in range(64)])
    np.testing.assert_allclose(means, robust.robust_values)
    assert plain.robust_replays is None
    # The noisy mean is below the optimistic noise-free max.
    assert robust.value < plain.value
    assert plain.robust_children.size == 0


class TwoRoutesGame(CliffGame):
    """Macro 0 "cliff" (as CliffGame) and macro 1 "safe": reward 0.5 whatever the noise.

    Noise-free, the cliff route's best trial (~0.8) beats the safe route (0.5), so A* is the
    cliff; replayed under noise the cliff's best candidates are worth less than 0.5."""

    def macros(self, state):
        return ("cliff", "safe")

    def _route(self, macro, x):
        return self._score(x) if macro == "cliff" else np.full(len(x), 0.5)

    def simulate(self, state, macro, micros):
        x = micros[:, 0]
        return [("end", float(v)) for v in x], self._route(macro, x), np.ones(len(x), bool)

    def simulate_noisy(self, state, macro, micros, seed):
        self.noisy_rows.append(len(micros))
        x = micros[:, 0] + EXEC_SD * np.random.default_rng(seed).standard_normal(len(micros))
        return [("end", float(v)) for v in x], self._route(macro, x), np.ones(len(x), bool)


def test_robust_across_macros_can_change_the_macro():
    ev = CountingEvaluator(means={"cliff": [0.75], "safe": [0.5]})
    within = plan(TwoRoutesGame(), ev, "s0", SearchConfig(robust=200, robust_candidates=8), rng=2)
    assert within.macro == "cliff"  # robust re-ranks only the cliff's children
    game = TwoRoutesGame()
    across = plan(
        game,
        ev,
        "s0",
        SearchConfig(robust=200, robust_candidates=8, robust_across_macros=True),
        rng=2,
    )
    assert across.macro == "safe" and across.macro_index == 1
    assert across.value == pytest.approx(0.5)
    # The candidates span both routes (the 8 best, all cliff, and the safe route's best):
    # one noisy call per route.
    assert len(game.noisy_rows) == 2 and sum(game.noisy_rows) == 9 * 200
    assert np.max(across.tree.child_value[across.robust_children]) > 0.5
    # Replays of both per-route calls map back to their candidates: each candidate's M rows,
    # and their means are the robust values.
    rep = across.robust_replays
    assert np.bincount(rep.candidate).tolist() == [200] * 9
    for c in range(9):
        assert rep.value[rep.candidate == c].mean() == pytest.approx(across.robust_values[c])


class _BatchTwoRoutesGame(TwoRoutesGame):
    """TwoRoutesGame that replays candidates of both routes in one simulate_noisy_batch."""

    def __init__(self):
        super().__init__()
        self.batch_rows = []

    def simulate_noisy_batch(self, state, macros, micros, seed):
        self.batch_rows.append(len(micros))
        x = micros[:, 0] + EXEC_SD * np.random.default_rng(seed).standard_normal(len(micros))
        reward = np.array([self._route(m, x[i : i + 1])[0] for i, m in enumerate(macros)])
        return [("end", float(v)) for v in x], reward, np.ones(len(x), bool)


def test_robust_across_macros_in_one_noisy_batch_call():
    ev = CountingEvaluator(means={"cliff": [0.75], "safe": [0.5]})
    config = SearchConfig(robust=200, robust_candidates=8, robust_across_macros=True)
    game = _BatchTwoRoutesGame()
    across = plan(game, ev, "s0", config, rng=2)
    # Both routes' candidates (9) in ONE call, and the same choice as one call per route.
    assert game.noisy_rows == [] and game.batch_rows == [9 * 200]
    assert across.stats.noisy_simulate_calls == 1
    assert across.macro == "safe" and across.value == pytest.approx(0.5, abs=0.05)


class _ListMacrosGame(TwoRoutesGame):
    """TwoRoutesGame whose macros are lists (macros are opaque to the search)."""

    def macros(self, state):
        return (["cliff"], ["safe"])

    def _route(self, macro, x):
        return super()._route(macro[0], x)


def test_robust_replays_of_list_macros_use_the_per_macro_call():
    ev = CountingEvaluator(means={"cliff": [0.75], "safe": [0.5]})
    ev.policy = lambda state, macros: np.array(
        [[0.75] if m == ["cliff"] else [0.5] for m in macros]
    )
    config = SearchConfig(robust=50, robust_candidates=4, robust_across_macros=True)
    game = _ListMacrosGame()
    d = plan(game, ev, "s0", config, rng=2)
    assert len(game.noisy_rows) == 2 and sum(game.noisy_rows) == len(d.robust_children) * 50
    assert d.macro in (["cliff"], ["safe"])


def test_robust_needs_a_noisy_game():
    with pytest.raises(TypeError, match="simulate_noisy"):
        plan(SequenceGame([0.0] * 10), CountingEvaluator(), "s0", SearchConfig(robust=8), rng=0)


def test_robust_halving_spends_the_replays_on_the_candidates_still_in():
    """``robust_halving=h``: after the first M replays each, h rounds each keep the better half
    (rounded up) of the candidates still in and give each as many replays again; the choice
    is the best of those left. Here 12 candidates: 12 x 20, then 6 x 20, 3 x 40 and 2 x 80,
    so the two finalists have 160 replays each."""
    evaluator = CountingEvaluator(means={"shot": [0.6]})
    config = SearchConfig(robust=20, robust_candidates=12, robust_halving=3)
    game = CliffGame()
    d = plan(game, evaluator, "s0", config, rng=4)
    assert game.noisy_rows == [12 * 20, 6 * 20, 3 * 40, 2 * 80]
    assert d.stats.noisy_simulate_calls == 4
    rep = d.robust_replays
    counts = np.bincount(rep.candidate, minlength=12)
    assert sorted(counts.tolist()) == [20] * 6 + [40] * 3 + [80] + [160] * 2
    # Each round kept the better half by the mean over the replays so far.
    first = np.array([rep.value[rep.candidate == c][:20].mean() for c in range(12)])
    np.testing.assert_array_equal(counts > 20, np.isin(np.arange(12), np.argsort(-first)[:6]))
    # The robust values are the means over every replay of a candidate; the pick is the
    # better finalist, even where an eliminated candidate's fewer replays averaged more.
    means = np.array([rep.value[rep.candidate == c].mean() for c in range(12)])
    np.testing.assert_allclose(d.robust_values, means)
    finalists = np.flatnonzero(counts == 160)
    pick = finalists[np.argmax(means[finalists])]
    assert d.child == d.robust_children[pick] and d.value == pytest.approx(means[pick])
    # The first round is the one-round search's, replay for replay (the same seed stream).
    one = plan(CliffGame(), evaluator, "s0", replace(config, robust_halving=0), rng=4)
    np.testing.assert_array_equal(one.robust_replays.value, rep.value[: 12 * 20])
    np.testing.assert_array_equal(one.robust_children, d.robust_children)
    # More rounds than halvings left stop at one candidate.
    game = CliffGame()
    plan(game, evaluator, "s0", replace(config, robust_candidates=3, robust_halving=5), rng=4)
    assert game.noisy_rows == [3 * 20, 2 * 20, 1 * 40]
    # A search (rng 1) where an eliminated candidate's 20 replays averaged more than either
    # finalist's 160: the finalist is still the choice.
    d = plan(CliffGame(), evaluator, "s0", config, rng=1)
    rep = d.robust_replays
    counts = np.bincount(rep.candidate, minlength=12)
    assert np.argmax(d.robust_values) not in np.flatnonzero(counts == 160)
    assert counts[list(d.robust_children).index(d.child)] == 160


def test_robust_halving_across_macros_per_macro_and_batched_agree():
    """Halving rounds go through the same calls as the first: one simulate_noisy_batch per
    round where the game has it, else one simulate_noisy per macro still in; the candidates
    left keep their macro, and both paths make the same choice."""
    ev = CountingEvaluator(means={"cliff": [0.75], "safe": [0.5]})
    config = SearchConfig(
        robust=50, robust_candidates=8, robust_across_macros=True, robust_halving=2
    )
    batched, per_macro = _BatchTwoRoutesGame(), TwoRoutesGame()
    a = plan(batched, ev, "s0", config, rng=2)
    b = plan(per_macro, ev, "s0", config, rng=2)
    assert batched.noisy_rows == [] and batched.batch_rows == [9 * 50, 5 * 50, 3 * 100]
    assert sum(per_macro.noisy_rows) == 9 * 50 + 5 * 50 + 3 * 100
    assert a.macro == b.macro == "safe"
    np.testing.assert_array_equal(a.robust_children, b.robust_children)


def test_robust_halving_must_not_be_negative():
    with pytest.raises(ValueError, match="robust_halving"):
        SearchConfig(robust=8, robust_halving=-1)


# --- anytime stopping -----------------------------------------------------------------


def _marginal_improvement_script():
    """0.5, then 29 values alternating 0.0 / 0.4 (SD about 0.2), then 0.6 at trial 31 (a
    gain of 0.1 over Q* = 0.5), then the alternation again."""
    noise = [0.0, 0.4] * 200
    return np.array([0.5] + noise[:29] + [0.6] + noise)


def test_anytime_stopping_ignores_a_marginal_late_improvement():
    # At trial 31, n = 30 and the window's SD (0.6 included) is 0.213. The t-test margin
    # 2 * 0.213 / sqrt(30) = 0.078 < 0.1: refresh, and the search goes on for max_steps more.
    # The anytime margin 0.213 * sqrt(31 * ln(31 / 0.0025)) / 30 = 0.121 > 0.1: no refresh,
    # so it stops at trial 1 + 41.
    script = _marginal_improvement_script()
    ttest = plan(SequenceGame(script), CountingEvaluator(), "s0", SearchConfig(max_steps=40))
    anytime_config = SearchConfig(max_steps=40, stopping="anytime")
    anytime = plan(SequenceGame(script), CountingEvaluator(), "s0", anytime_config)
    assert ttest.refreshes == (1, 31) and ttest.num_trials == 31 + 41
    assert anytime.refreshes == (1,) and anytime.num_trials == 1 + 41
    # Both still pick the best value they saw.
    assert ttest.value == anytime.value == 0.6


def test_anytime_stopping_refreshes_less_on_noise():
    rng = np.random.default_rng(8)
    refreshes = {"ttest": [], "anytime": []}
    for _ in range(10):
        script = rng.normal(0.0, 0.3, size=5000)
        for rule in refreshes:
            config = SearchConfig(stopping=rule, max_steps=50, batch_size=16)
            d = plan(SequenceGame(script), CountingEvaluator(), "s0", config, rng=0)
            refreshes[rule].append(len(d.refreshes))
    assert np.mean(refreshes["anytime"]) < np.mean(refreshes["ttest"])


# --- depth 2 --------------------------------------------------------------------------


class TrapGame:
    """From s0, "trap" leads to T and "safe" to S (reward 0, not terminal). Every shot
    from T scores -1 and every shot from S scores 0.6 (terminal). An evaluator that rates T
    at 0.9 and S at 0.5 lures a depth-1 search into the trap; depth 2 sees through it."""

    micro_space = MicroSpace(low=np.array([-1.0]), high=np.array([1.0]), sigma=np.array([0.2]))

    def __init__(self):
        self.calls = []

    def macros(self, state):
        return {"s0": ("trap", "safe"), "T": ("x", "x2"), "S": ("y",)}.get(state, ())

    def simulate(self, state, macro, micros):
        k = len(micros)
        self.calls.append((state, macro, k))
        if state == "s0":
            nxt = "T" if macro == "trap" else "S"
            return [nxt] * k, np.zeros(k), np.zeros(k, dtype=bool)
        reward = -1.0 if state == "T" else 0.6
        return ["end"] * k, np.full(k, reward), np.ones(k, dtype=bool)


def _trap_evaluator():
    return CountingEvaluator(q_table={"s0": 0.0, "T": 0.9, "S": 0.5})


def test_depth_two_avoids_a_state_the_evaluator_overrates():
    config = SearchConfig(max_steps=10, batch_size=4, gamma=0.9)
    shallow = plan(TrapGame(), _trap_evaluator(), "s0", config, rng=0)
    assert shallow.macro == "trap" and shallow.value == pytest.approx(0.9 * 0.9)
    game, evaluator = TrapGame(), _trap_evaluator()
    deep_config = SearchConfig(max_steps=10, batch_size=4, gamma=0.9, depth=2, depth2_trials=3)
    deep = plan(game, evaluator, "s0", deep_config, rng=0)
    assert deep.macro == "safe" and deep.value == pytest.approx(0.9 * 0.6)
    np.testing.assert_allclose(deep.macro_values, [0.9 * -1.0, 0.9 * 0.6])

    tree = deep.tree
    root_children = np.flatnonzero(tree.child_trial != NOT_A_TRIAL)
    assert len(root_children) == deep.num_trials == tree.num_nodes - 1
    for child in root_children:
        node = tree.child_next_node[child]
        assert tree.node_depth[node] == 1
        # The trial value is r + gamma * (value of the second-level node).
        assert tree.child_value[child] == pytest.approx(0.9 * tree.node_value(node))
        assert tree.node_visits(node).sum() == 3  # depth2_trials
    # Bounded cost: per batch, one q call for the s' and one for the s''; second-level rows
    # at most depth2_trials per root trial; one simulate call per (s', macro).
    assert deep.stats.q_calls <= 1 + 2 * deep.stats.batches
    second_rows = sum(k for state, _, k in game.calls if state != "s0")
    assert second_rows == 3 * 4 * deep.stats.batches
    assert all(k <= 3 for state, _, k in game.calls if state != "s0")


def test_depth_two_leaves_terminal_trials_alone():
    # Every root trial of the cliff game is terminal: depth 2 has nothing to search.
    evaluator = CountingEvaluator(means={"shot": [0.6]})
    one = plan(CliffGame(), evaluator, "s0", SearchConfig(max_steps=30), rng=2)
    two = plan(CliffGame(), evaluator, "s0", SearchConfig(max_steps=30, depth=2), rng=2)
    np.testing.assert_array_equal(one.trials.value, two.trials.value)
    assert two.tree.num_nodes == 1 and two.stats.policy_calls == 1


class NeedleGame:
    """Two macros; "needle" scores 1 only within 1e-6 of its policy mean 0.4 (a shot found by
    simulation, exact but fragile), otherwise -1; "wide" scores 0.2 anywhere. All terminal."""

    micro_space = ONE_DIM

    def macros(self, state):
        return ("needle", "wide")

    def simulate(self, state, macro, micros):
        x = np.asarray(micros)[:, 0]
        if macro == "needle":
            r = np.where(np.abs(x - 0.4) < 1e-6, 1.0, -1.0)
        else:
            r = np.full(len(x), 0.2)
        return [None] * len(x), r, np.ones(len(x), bool)


@pytest.mark.parametrize("k", [1, 16])
def test_mean_first_tries_the_policy_itself_once_per_macro(k):
    ev = CountingEvaluator(means={"needle": [0.4], "wide": [0.0]})
    base = SearchConfig(batch_size=k, max_steps=20, max_trials=60)
    paper = plan(NeedleGame(), ev, "s", base, rng=3)
    assert paper.macro == "wide"  # Gaussian trials never hit the needle
    d = plan(NeedleGame(), ev, "s", replace(base, mean_first=True), rng=3)
    assert d.macro == "needle" and d.value == pytest.approx(1.0)
    assert d.micro[0] == pytest.approx(0.4, abs=1e-12)
    # Exactly one noise-free trial per macro: the rest explore as before.
    subs = d.tree.subs_of(ROOT)
    for sub, mean in zip(subs, (0.4, 0.0)):
        played = d.tree.child_micro[d.tree.children_of(sub), 0]
        assert np.sum(played == mean) == 1
    assert d.num_trials > 2


def test_micro_spaces_that_no_search_can_sample_are_refused():
    """NaN bounds (which made the planner return a NaN micro), crossed bounds, a negative or
    infinite sigma, no dimension, a ragged shape: ValueError; an open side (inf) is fine."""
    ok = dict(low=[0.0], high=[1.0], sigma=[0.1])
    for change, message in [
        (dict(low=[float("nan")]), "not NaN"),
        (dict(high=[float("nan")]), "not NaN"),
        (dict(low=[2.0]), "high must be >= low"),
        (dict(sigma=[-0.1]), "sigma must be finite and >= 0"),
        (dict(sigma=[float("inf")]), "sigma must be finite and >= 0"),
        (dict(low=[], high=[], sigma=[]), "at least one dimension"),
        (dict(low=[0.0, 0.0]), "share one shape"),
    ]:
        with pytest.raises(ValueError, match=message):
            MicroSpace(**dict(ok, **change))
    open_side = MicroSpace(low=[-np.inf], high=[1.0], sigma=[0.1])
    np.testing.assert_array_equal(open_side.clip(np.array([[-5.0], [3.0]])), [[-5.0], [1.0]])
