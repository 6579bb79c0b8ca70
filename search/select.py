"""Macro selection: the paper's UCB-like tree select policy (§III-C, "Tree select policies").

Score of sub-node ``A`` of a common node ``s``::

    alpha * Q(s, A) + (1 - alpha) * sqrt(sum_A' N(s, A') / N(s, A))

Sub-nodes with ``N(s, A) == 0`` (whose bonus is infinite) are chosen first, lowest index
first; ties between finite scores go to the lowest index as well (``np.argmax`` semantics),
so selection is fully deterministic.
"""

from __future__ import annotations

import math

import numpy as np

#: Score given to unvisited sub-nodes: they always win, and among them the lowest index.
UNVISITED_SCORE = np.inf


def ucb_scores(values: np.ndarray, visits: np.ndarray, alpha: float) -> np.ndarray:
    """Select scores of every sub-node of one common node.

    Args:
        values: float ``[num_macros]``, ``Q(s, A)`` as currently known (the sub-node value).
        visits: int ``[num_macros]``, ``N(s, A)``.
        alpha: exploitation weight in ``[0, 1]``.

    Returns:
        float ``[num_macros]``; ``UNVISITED_SCORE`` where ``visits == 0``.
    """
    values = np.asarray(values, dtype=np.float64)
    visits = np.asarray(visits, dtype=np.float64)
    if values.shape != visits.shape or values.ndim != 1:
        raise ValueError(
            f"values and visits must both be [num_macros]: {values.shape}, {visits.shape}"
        )
    total = visits.sum()
    visited = visits > 0
    scores = np.full(values.shape, UNVISITED_SCORE)
    bonus = np.sqrt(total / visits[visited])
    scores[visited] = alpha * values[visited] + (1.0 - alpha) * bonus
    return scores


def select_macro(values: np.ndarray, visits: np.ndarray, alpha: float) -> int:
    """Index of the sub-node the select rule picks (unvisited first, ties to lowest index)."""
    if len(values) == 0:
        raise ValueError("cannot select among zero macros")
    # argmax returns the first maximum, which is the documented tie-break (also among the
    # infinite scores of unvisited sub-nodes).
    return int(np.argmax(ucb_scores(values, visits, alpha)))


def select_batch(values: np.ndarray, visits: np.ndarray, alpha: float, k: int) -> np.ndarray:
    """Macros for ``k`` proposals made before any of their outcomes is known.

    Each proposal is chosen by ``select_macro`` with the visits as if every earlier
    proposal of the batch had already been made ("virtual visits"); values are not
    updated inside the batch because the outcomes are not known yet. With ``k = 1`` this
    is exactly ``select_macro``; with ``alpha = 0`` the sequence is the one ``k``
    sequential selections would make whatever the outcomes.

    Returns:
        int ``[k]``, the macro index of each proposal, in proposal order.
    """
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    if len(values) == 0:
        raise ValueError("cannot select among zero macros")
    # Plain Python on the few macros of a node: numpy's per-call overhead dominated the
    # planner's time at K = 64. Same arithmetic as ``ucb_scores`` (IEEE doubles, correctly
    # rounded sqrt), same first-maximum tie-break.
    vals = np.asarray(values, dtype=np.float64).tolist()
    vis = np.asarray(visits, dtype=np.int64).tolist()
    total = float(sum(vis))
    beta = 1.0 - alpha
    aq = [alpha * q for q in vals]
    sqrt = math.sqrt
    macros = range(len(vals))
    chosen = [0] * k
    for i in range(k):
        if 0 in vis:
            best = vis.index(0)  # the first unvisited sub-node wins outright
        else:
            best, best_score = 0, -math.inf
            for a in macros:
                score = aq[a] + beta * sqrt(total / vis[a])
                if score > best_score:
                    best, best_score = a, score
        chosen[i] = best
        vis[best] += 1
        total += 1.0
    return np.array(chosen, dtype=np.int64)
