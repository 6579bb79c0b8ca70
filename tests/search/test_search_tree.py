"""The struct-of-arrays tree: sub-node values, best children, growth and shrinking."""

import numpy as np
import pytest

from search import Tree
from search.tree import NO_CHILD, NO_PARENT, NOT_A_TRIAL, ROOT, UNEXPANDED


def _root(tree, prior=(0.3, -0.2, 0.6)):
    macros = ["a", "b", "c"][: len(prior)]
    return tree.add_node("s0", macros, np.array(prior), np.zeros((len(prior), 2)))


def test_prior_until_a_child_then_max_of_children():
    tree = Tree.empty(micro_dim=2)
    assert _root(tree) == ROOT
    np.testing.assert_array_equal(tree.node_values(ROOT), [0.3, -0.2, 0.6])
    subs = tree.subs_of(ROOT)
    # The first child replaces the prior even when it is worse ...
    tree.add_child(int(subs[2]), np.array([0.1, 0.2]), -0.5, True, -0.5, "x", trial=1)
    assert tree.sub_value[subs[2]] == -0.5
    # ... later children raise it to their max, never lower it.
    tree.add_child(int(subs[2]), np.array([0.0, 0.0]), 0.4, True, 0.4, "y", trial=2)
    tree.add_child(int(subs[2]), np.array([0.0, 0.1]), 0.1, True, 0.1, "z", trial=3)
    assert tree.sub_value[subs[2]] == 0.4
    assert tree.sub_best_child[subs[2]] == 1
    assert tree.sub_visits.tolist()[:3] == [0, 0, 3]
    np.testing.assert_array_equal(tree.node_values(ROOT), [0.3, -0.2, 0.4])
    assert tree.node_value(ROOT) == 0.4
    assert tree.sub_best_child[subs[0]] == NO_CHILD
    assert tree.children_of(int(subs[2])).tolist() == [0, 1, 2]


def test_ties_keep_the_earlier_child():
    tree = Tree.empty(micro_dim=2)
    _root(tree)
    sub = int(tree.subs_of(ROOT)[0])
    tree.add_child(sub, np.zeros(2), 0.5, True, 0.5, "x")
    tree.add_child(sub, np.ones(2), 0.5, True, 0.5, "y")
    assert tree.sub_best_child[sub] == 0


def test_growth_shrink_and_shapes():
    tree = Tree.empty(micro_dim=2)
    _root(tree)
    subs = tree.subs_of(ROOT)
    rng = np.random.default_rng(0)
    values = rng.uniform(-1, 1, size=300)
    for i, v in enumerate(values):
        tree.add_child(int(subs[i % 3]), rng.uniform(size=2), v, bool(i % 2), v, ("s", i), i + 1)
    child = tree.num_children - 1
    tree.add_node("s1", ["p", "q"], np.array([0.1, 0.2]), np.zeros((2, 2)), parent_child=child)
    tree.shrink()
    assert tree.child_micro.shape == (300, 2)
    assert tree.child_value.shape == tree.child_trial.shape == (300,)
    assert len(tree.child_next_state) == 300
    assert tree.sub_policy.shape == (5, 2) and tree.sub_value.shape == (5,)
    assert tree.node_first_sub.tolist() == [0, 3]
    assert tree.node_parent_child.tolist() == [NO_PARENT, child]
    assert tree.node_depth.tolist() == [0, 1]
    assert tree.child_next_node[child] == 1 and tree.child_next_node[0] == UNEXPANDED
    # Rows made by every growth (16 to 512) start unexpanded.
    assert (np.delete(tree.child_next_node, child) == UNEXPANDED).all()
    for a in range(3):
        assert tree.sub_value[subs[a]] == values[a::3].max()
        assert tree.sub_visits[subs[a]] == 100
    assert tree.child_trial[0] == 1 and NOT_A_TRIAL == 0


def test_bad_evaluator_shapes_are_rejected():
    tree = Tree.empty(micro_dim=2)
    with pytest.raises(ValueError):
        tree.add_node("s", ["a", "b"], np.zeros(3), np.zeros((2, 2)))
    with pytest.raises(ValueError):
        tree.add_node("s", ["a", "b"], np.zeros(2), np.zeros((2, 3)))
    with pytest.raises(ValueError):
        tree.add_node("s", ["a"], np.array([np.nan]), np.zeros((1, 2)))
    with pytest.raises(IndexError):
        tree.add_child(0, np.zeros(2), 0.0, True, 0.0, "x")
    _root(tree)
    with pytest.raises(IndexError, match="no child 0"):
        tree.add_node("s1", ["p"], np.zeros(1), np.zeros((1, 2)), parent_child=0)
    assert tree.num_nodes == 1


def test_add_children_rejects_ragged_rows_and_bad_values_without_writing():
    tree = Tree.empty(micro_dim=2)
    _root(tree)
    with pytest.raises(ValueError, match="2 next states"):
        tree.add_children([0], np.zeros((1, 2)), [0.0], [True], [0.0], "xy", [1])
    with pytest.raises((TypeError, ValueError)):
        tree.add_children([0, 1], np.zeros((2, 2)), [0.0] * 2, [True] * 2, [0.0, "x"], "ab", [1, 2])
    assert tree.num_children == 0 and tree.child_next_state == []
    assert tree.sub_visits[: tree.num_subs].tolist() == [0, 0, 0]


def test_add_children_is_add_child_row_by_row():
    # Batches of 1..40 rows with ties (values on a coarse grid), repeats of a sub-node within
    # a batch and growth past the initial capacity: the same arrays as one call per row.
    rng = np.random.default_rng(0)
    one, many = Tree.empty(micro_dim=2), Tree.empty(micro_dim=2)
    for t in (one, many):
        _root(t)
    trial = 1
    for b in (1, 5, 40, 3, 17):
        subs = rng.integers(0, 3, b)
        micros = rng.normal(size=(b, 2))
        values = rng.integers(-2, 3, b) / 2.0
        terminal = rng.random(b) < 0.5
        states = [f"s{trial + i}" for i in range(b)]
        for i in range(b):
            one.add_child(
                int(subs[i]),
                micros[i],
                values[i],
                bool(terminal[i]),
                values[i],
                states[i],
                trial=trial + i,
            )
        # Values as an array or as a list of floats (what the planner hands over).
        ids = many.add_children(
            subs,
            micros,
            values,
            terminal,
            values if b % 2 else values.tolist(),
            states,
            np.arange(trial, trial + b),
        )
        assert ids.tolist() == list(range(many.num_children - b, many.num_children))
        trial += b
    one.shrink()
    many.shrink()
    for field in (
        "sub_visits",
        "sub_value",
        "sub_best_child",
        "child_sub",
        "child_micro",
        "child_value",
        "child_terminal",
        "child_trial",
        "child_next_node",
    ):
        np.testing.assert_array_equal(getattr(one, field), getattr(many, field), err_msg=field)
    assert one.child_next_state == many.child_next_state
    with pytest.raises(IndexError):
        many.add_children([7], np.zeros((1, 2)), [0.0], [True], [0.0], ["x"], [99])
    # The first bad sub-node is named, whichever side of the range it is on.
    with pytest.raises(IndexError, match="no sub-node -1"):
        many.add_children([0, -1], np.zeros((2, 2)), [0.0] * 2, [True] * 2, [0.0] * 2, "xy", [1, 2])
