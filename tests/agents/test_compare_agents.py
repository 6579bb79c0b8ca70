"""The paired statistics of benchmarks/compare_agents.py (exact McNemar)."""

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from compare_agents import mcnemar  # noqa: E402


def test_mcnemar_counts_discordant_games_and_gives_the_exact_binomial_p():
    a = [1, 1, 1, 0, 1, 0]
    b = [0, 0, 0, 0, 1, 1]
    only_a, only_b, p = mcnemar(a, b)
    assert (only_a, only_b) == (3, 1)
    # Two-sided exact: 2 * P(X <= 1), X ~ Binomial(4, 1/2) = 2 * 5/16.
    assert p == pytest.approx(2 * (math.comb(4, 0) + math.comb(4, 1)) / 16)
    assert mcnemar([1, 0], [1, 0])[2] == 1.0  # no discordant game: no evidence
    # 20 games only the first ran out, none only the second: p = 2 / 2^20.
    assert mcnemar([1] * 20, [0] * 20)[2] == pytest.approx(2.0**-19)
