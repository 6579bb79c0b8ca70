"""Scripted games and evaluators shared by the search tests (``conftest.py`` loads this
module as ``search_testkit``)."""

from __future__ import annotations

import numpy as np

from search import MicroSpace

ONE_DIM = MicroSpace(low=np.array([-1.0]), high=np.array([1.0]), sigma=np.array([0.3]))


class CountingEvaluator:
    """``Q(s, A)`` from a table keyed by state (``default`` otherwise), ``pi = means``.

    Records every call so tests can check batching and what was asked.
    """

    def __init__(self, q_table=None, default=0.0, means=None, dim=1):
        self.q_table = {} if q_table is None else dict(q_table)
        self.default = default
        self.means = means
        self.dim = dim
        self.q_calls = []  # list of lists of states
        self.policy_calls = []

    def q(self, states, macros_per_state):
        self.q_calls.append(list(states))
        out = []
        for state, macros in zip(states, macros_per_state):
            value = self.q_table.get(state, self.default)
            out.append(np.broadcast_to(np.asarray(value, dtype=float), (len(macros),)).copy())
        return out

    def policy(self, state, macros):
        self.policy_calls.append(state)
        if self.means is None:
            return np.zeros((len(macros), self.dim))
        return np.array([self.means[m] for m in macros], dtype=float).reshape(len(macros), -1)


class SequenceGame:
    """One macro; the ``i``-th simulated row (over all calls) scores ``values[i]``.

    Every row is terminal, so a trial's value is exactly the scripted value, whatever the
    micro: the renewal rule then sees a fixed sequence and its stop is known in advance.
    """

    micro_space = ONE_DIM

    def __init__(self, values, macros=("only",)):
        self.values = np.asarray(values, dtype=float)
        self.macro_list = tuple(macros)
        self.row = 0
        self.calls = []  # (macro, K)

    def macros(self, state):
        return self.macro_list

    def simulate(self, state, macro, micros):
        k = micros.shape[0]
        self.calls.append((macro, k))
        rows = np.arange(self.row, self.row + k)
        self.row += k
        return [("leaf", int(i)) for i in rows], self.values[rows], np.ones(k, dtype=bool)


class MicroHashGame:
    """Several macros; a row's reward is a fixed smooth-but-wiggly function of (macro, micro).

    Terminal, deterministic and independent of call order, so two searches that propose the
    same micros see the same values however they batch them.
    """

    micro_space = MicroSpace(
        low=np.array([-1.0, -1.0]), high=np.array([1.0, 1.0]), sigma=np.array([0.4, 0.4])
    )

    def __init__(self, num_macros=3):
        self.macro_list = tuple(range(num_macros))
        self.calls = []

    def macros(self, state):
        return self.macro_list

    def simulate(self, state, macro, micros):
        self.calls.append((macro, micros.shape[0]))
        reward = np.tanh(np.sin(7.0 * micros[:, 0] + 3.0 * macro) + np.cos(5.0 * micros[:, 1]))
        return [(macro, tuple(m)) for m in micros], reward, np.ones(len(micros), dtype=bool)
