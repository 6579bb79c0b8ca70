"""Algorithm 1 (renewal exploration) against a hand-worked sequence, and the anytime rule."""

import math

import numpy as np
import pytest

from search import RenewalRule, SearchConfig
from search.renewal import RenewalStep, anytime_margin, ttest_margin

R, C, S = RenewalStep.REFRESH, RenewalStep.CONTINUE, RenewalStep.STOP


def test_hand_worked_sequence():
    # max_steps = 3, margin = 2 * SD / sqrt(n), SD the sample SD of {Q_i : l* < i <= l}.
    rule = RenewalRule(max_steps=3, t_multiplier=2.0, q_star_init=-1.0)
    steps = [
        (0.0, R),  # l=1: n=1, SD=0 -> 0 - (-1) > 0: refresh, Q*=0, l*=1
        (0.5, R),  # l=2: n=1, SD=0 -> 0.5 > 0: refresh, Q*=0.5, l*=2
        (0.4, C),  # l=3: n=1: 0.4 - 0.5 < 0; n=1 <= 3
        (0.7, C),  # l=4: {0.4,0.7} SD=0.2121, margin=2*0.2121/sqrt2=0.3 > 0.2
        (0.9, R),  # l=5: {0.4,0.7,0.9} SD=0.2517, margin=0.2906 < 0.4: refresh, l*=5
        (0.2, C),  # l=6: n=1
        (0.95, C),  # l=7: {0.2,0.95} SD=0.5303, margin=0.75 > 0.05: beats Q* but not enough
        (0.3, C),  # l=8: n=3 <= 3
        (0.1, S),  # l=9: n=4 > 3: stop
    ]
    for q, verdict in steps:
        assert rule.update(q) is verdict, (rule.l, q)
    assert rule.refreshes == [1, 2, 5]
    assert rule.stop_trial == 9
    assert rule.q_star == 0.9 and rule.l_star == 5
    with pytest.raises(RuntimeError):
        rule.update(1.0)


HAND_WORKED = [0.0, 0.5, 0.4, 0.7, 0.9, 0.2, 0.95, 0.3, 0.1]


@pytest.mark.parametrize("chunk", [1, 2, 4, 9, 64])
def test_feeding_values_in_chunks_is_updating_one_by_one(chunk):
    # feed() (what the planner calls once per batch) takes values until the stop, and the
    # rule ends where nine single updates leave it whatever the chunking; the values after
    # the stopping one are not taken.
    rule = RenewalRule(max_steps=3, t_multiplier=2.0, q_star_init=-1.0)
    values = HAND_WORKED + [5.0] * 10  # the stop comes at the 9th value
    taken, verdicts = 0, []
    while rule.stop_trial is None:
        used, verdict = rule.feed(values[taken : taken + chunk])
        taken += used
        verdicts.append(verdict)
    assert taken == 9 and verdicts[-1] is S
    assert rule.refreshes == [1, 2, 5] and rule.stop_trial == 9 and rule.l == 9
    with pytest.raises(RuntimeError):
        rule.feed([0.0])


def test_a_bad_value_in_a_chunk_leaves_the_trials_before_it():
    rule = RenewalRule(max_steps=3, t_multiplier=2.0, q_star_init=-1.0)
    with pytest.raises(ValueError, match="finite"):
        rule.feed([0.0, 0.5, 0.4, math.nan, 0.7])
    assert rule.l == 3 and rule.refreshes == [1, 2]
    # ... and goes on as if the bad value had never come.
    for q, verdict in zip(HAND_WORKED[3:], [C, R, C, C, C, S]):
        assert rule.update(q) is verdict


def test_feed_gives_what_the_margin_method_gives_to_the_bit():
    # feed computes the t-test margin inline; a rule whose margin is the method (as a
    # subclass overriding it gets) must take the same decisions on the same values.
    calls = []

    class ByMethod(RenewalRule):
        def margin(self, sd, n):
            calls.append(n)
            return ttest_margin(sd, n, self.t_multiplier)

    rng = np.random.default_rng(3)
    for case in range(200):
        steps, mult = int(rng.integers(2, 30)), float(rng.choice([0.0, 1.0, 2.0, 3.5]))
        values = np.round(rng.normal(size=400), int(rng.integers(1, 4)))  # ties included
        a, b = RenewalRule(steps, mult), ByMethod(steps, mult)
        for chunk in np.array_split(values, 7):
            if a.stop_trial is None:
                assert a.feed(chunk.tolist()) == b.feed(chunk.tolist()), case
        assert (a.l, a.l_star, a.q_star, a.refreshes, a.stop_trial) == (
            b.l,
            b.l_star,
            b.q_star,
            b.refreshes,
            b.stop_trial,
        ), case
        assert a._m2 == b._m2 and a._mean == b._mean
    assert len(calls) > 1000  # the override was used


def test_a_margin_set_on_the_instance_or_a_replaced_ttest_margin_is_used(monkeypatch):
    # feed's inline margin stands in for the module's own functions only.
    wide = RenewalRule(max_steps=5)
    wide.margin = lambda sd, n: 1e9
    assert [wide.update(q) for q in (0.5, 0.6, 0.7)] == [C, C, C]
    import search.renewal as renewal

    monkeypatch.setattr(renewal, "ttest_margin", lambda sd, n, t=2.0: 1e9)
    rule = RenewalRule(max_steps=5)
    assert [rule.update(q) for q in (0.5, 0.6, 0.7)] == [C, C, C]
    monkeypatch.undo()
    rule = RenewalRule(max_steps=5)
    assert [rule.update(q) for q in (0.5, 0.6, 0.7)] == [R, R, R]


def test_margin_on_the_worked_window():
    rule = RenewalRule(max_steps=10)
    for q in (1.0, -0.5, -0.2, 0.1):  # refresh on 1.0, then a window of three
        rule.update(q)
    assert rule.window_size == 3
    assert rule.window_sd == pytest.approx(float(np.std([-0.5, -0.2, 0.1], ddof=1)))
    assert rule.margin(rule.window_sd, 3) == pytest.approx(2 * 0.3 / math.sqrt(3))


def test_sd_of_one_value_is_zero_so_any_improvement_refreshes():
    rule = RenewalRule(max_steps=5)
    assert rule.update(0.2) is R
    assert rule.window_sd == 0.0  # empty window right after a refresh
    assert rule.update(0.2 + 1e-9) is R  # a window of one value: margin 0
    assert rule.update(0.2 + 1e-9) is C  # strict: an equal value does not refresh


def test_no_improvement_stops_after_max_steps_plus_one():
    rule = RenewalRule(max_steps=200)
    verdicts = [rule.update(0.0) for _ in range(202)]
    assert verdicts[0] is R  # 0 > -1
    assert all(v is C for v in verdicts[1:201])
    assert verdicts[201] is S and rule.stop_trial == 202  # l - l* = 201 > 200


def test_a_value_equal_to_the_initial_record_does_not_refresh():
    rule = RenewalRule(max_steps=2)
    assert [rule.update(-1.0) for _ in range(3)] == [C, C, S]
    assert rule.refreshes == []


def test_from_config_uses_the_papers_defaults():
    rule = RenewalRule.from_config(SearchConfig())
    assert (rule.max_steps, rule.t_multiplier, rule.q_star, rule.stopping) == (
        200,
        2.0,
        -1.0,
        "ttest",
    )
    with pytest.raises(ValueError):
        rule.update(float("nan"))


def test_anytime_margin_formula():
    # n = 1, alpha = 0.05, rho = 1: sqrt(2 * ln(2 / 0.0025)) = 3.6564...
    assert anytime_margin(1.0, 1, 0.05, 1.0) == pytest.approx(math.sqrt(2 * math.log(800)))
    # n = 100: sqrt(101 * ln(101 / 0.0025)) / 100
    assert anytime_margin(0.5, 100, 0.05, 1.0) == pytest.approx(
        0.5 * math.sqrt(101 * math.log(101 / 0.0025)) / 100
    )
    assert ttest_margin(0.5, 4, 2.0) == pytest.approx(0.5)
    # Wider than the fixed-n 2-SE margin at every n (alpha <= exp(-2)).
    n = np.arange(1, 20001)
    wide = np.array([anytime_margin(1.0, int(i)) for i in n])
    assert np.all(wide > 2.0 / np.sqrt(n))


def test_margins_before_any_value_and_at_a_tiny_alpha():
    """No values: no bound (inf), not a ZeroDivisionError. An alpha whose square underflows
    to 0 (1e-200) still has its finite margin: ln(1 / alpha^2) = 2 * 200 * ln(10)."""
    assert ttest_margin(1.0, 0) == math.inf and anytime_margin(1.0, 0) == math.inf
    want = math.sqrt(2 * (math.log(2) + 400 * math.log(10)))
    assert anytime_margin(1.0, 1, 1e-200, 1.0) == pytest.approx(want, rel=1e-12)
    assert anytime_margin(1.0, 1, 0.05, 1.0) == pytest.approx(math.sqrt(2 * math.log(800)), 1e-14)


def test_anytime_boundary_is_time_uniform_by_monte_carlo():
    # Known-SD Gaussian paths: the mixture boundary is crossed (at any n <= 400) by at most
    # about alpha of them, the repeated 2-SE test by many more.
    rng = np.random.default_rng(1)
    paths, steps = 2000, 400
    means = np.cumsum(rng.standard_normal((paths, steps)), axis=1) / np.arange(1, steps + 1)
    n = np.arange(1, steps + 1)
    anytime = np.array([anytime_margin(1.0, int(i), 0.05, 1.0) for i in n])
    crossed_anytime = np.mean(np.any(np.abs(means) >= anytime, axis=1))
    crossed_fixed = np.mean(np.any(np.abs(means) >= 2.0 / np.sqrt(n), axis=1))
    assert crossed_anytime <= 0.05 + 3 * math.sqrt(0.05 * 0.95 / paths)
    assert crossed_fixed > 0.3


def test_anytime_rule_refreshes_less_on_noise():
    rng = np.random.default_rng(2)
    stops = {"ttest": [], "anytime": []}
    refreshes = {"ttest": [], "anytime": []}
    for _ in range(30):
        values = rng.normal(0.0, 0.3, size=5000)
        for rule_name in stops:
            rule = RenewalRule(max_steps=50, stopping=rule_name)
            for q in values:
                if rule.update(q) is S:
                    break
            stops[rule_name].append(rule.stop_trial)
            refreshes[rule_name].append(len(rule.refreshes))
    # A wider margin means fewer refreshes (when the search then stops depends on where
    # the remaining refreshes fall, so no claim about that here).
    assert np.mean(refreshes["anytime"]) < np.mean(refreshes["ttest"])
    assert all(s is not None for s in stops["anytime"] + stops["ttest"])
