"""The search tree of the paper (§III-C), stored as a struct of arrays.

Three tables, each a set of parallel arrays indexed by one integer id:

* common nodes -- real states ``s`` (node ``ROOT`` is the state being planned for);
* sub-nodes -- pairs ``(s, A)``, one per macro of a common node, stored contiguously per
  node (``node_first_sub[n] .. node_first_sub[n] + node_num_subs[n] - 1``);
* children -- the micro trials of a sub-node: the micro played, the simulated outcome and
  the trial's value ``r + gamma * continuation``.

Values follow the paper: a sub-node's value is the maximum of its children's values, or the
evaluator's prior ``Q(s, A)`` while it has no child; a common node's value is the maximum
of its sub-nodes' values.

While the search runs, the arrays are over-allocated (their first dimension is a capacity
that doubles when full) and only the first ``num_nodes`` / ``num_subs`` / ``num_children``
rows are meaningful; ``shrink`` trims them, and the tree in a ``Decision`` is shrunk, so
there the leading dimension is exactly the count named in each shape comment.
"""

from __future__ import annotations

import dataclasses
from typing import Any, List, Sequence, Union

import numpy as np

#: Id of the root common node.
ROOT = 0
#: ``node_parent_child`` of the root: it was not reached through a trial.
NO_PARENT = -1
#: ``child_next_node`` of a child whose next state was not expanded into a common node.
UNEXPANDED = -1
#: ``sub_best_child`` of a sub-node without children.
NO_CHILD = -1
#: ``child_trial`` of a child made by a second-level search: it is not a renewal trial
#: (renewal trials are numbered from 1, as ``l`` in Algorithm 1).
NOT_A_TRIAL = 0

_INITIAL_CAPACITY = 16
_GROWTH_FACTOR = 2


def _grow(array: np.ndarray, needed: int) -> np.ndarray:
    """``array`` with a first dimension of at least ``needed`` (doubling), contents kept."""
    capacity = array.shape[0]
    if needed <= capacity:
        return array
    new_capacity = max(needed, capacity * _GROWTH_FACTOR, _INITIAL_CAPACITY)
    grown = np.zeros((new_capacity,) + array.shape[1:], dtype=array.dtype)
    grown[:capacity] = array
    return grown


@dataclasses.dataclass
class Tree:
    """Common nodes, sub-nodes and children of one search. See the module docstring.

    Build it with ``Tree.empty(micro_dim)``, ``add_node`` and ``add_child``.
    """

    micro_dim: int  # d, the number of micro dimensions
    num_nodes: int
    num_subs: int
    num_children: int

    # --- common nodes ---------------------------------------------------------------
    node_state: List[Any]  # [num_nodes] opaque game states
    node_parent_child: np.ndarray  # [num_nodes] int64 child that led here, NO_PARENT for ROOT
    node_depth: np.ndarray  # [num_nodes] int64, 0 for ROOT, 1 for states reached by a trial
    node_first_sub: np.ndarray  # [num_nodes] int64 id of the node's first sub-node
    node_num_subs: np.ndarray  # [num_nodes] int64 |Omega(s)|

    # --- sub-nodes (s, A) -----------------------------------------------------------
    sub_node: np.ndarray  # [num_subs] int64 common node the sub-node belongs to
    sub_macro: List[Any]  # [num_subs] opaque macro A
    sub_macro_index: np.ndarray  # [num_subs] int64 index of A in game.macros(s)
    sub_prior: np.ndarray  # [num_subs] float64 evaluator's Q(s, A)
    sub_policy: np.ndarray  # [num_subs, micro_dim] float64 evaluator's pi(s, A), unclipped
    sub_visits: np.ndarray  # [num_subs] int64 N(s, A): number of children
    sub_value: np.ndarray  # [num_subs] float64 max child value, sub_prior if no child
    sub_best_child: np.ndarray  # [num_subs] int64 child holding sub_value, NO_CHILD if none

    # --- children (micro trials of a sub-node) --------------------------------------
    child_sub: np.ndarray  # [num_children] int64 sub-node the trial was made from
    child_micro: np.ndarray  # [num_children, micro_dim] float64 micro played (clipped)
    child_reward: np.ndarray  # [num_children] float64 r from game.simulate
    child_terminal: np.ndarray  # [num_children] bool terminal flag from game.simulate
    child_value: np.ndarray  # [num_children] float64 r + gamma * continuation (0 if terminal)
    child_trial: np.ndarray  # [num_children] int64 renewal trial index l, NOT_A_TRIAL if none
    child_next_state: List[Any]  # [num_children] opaque next states s'
    child_next_node: np.ndarray  # [num_children] int64 common node of s', UNEXPANDED if none

    @classmethod
    def empty(cls, micro_dim: int) -> "Tree":
        """A tree with no node, for micros of ``micro_dim`` dimensions."""
        if micro_dim < 1:
            raise ValueError(f"micro_dim must be >= 1, got {micro_dim}")
        i64 = np.int64
        return cls(
            micro_dim=int(micro_dim),
            num_nodes=0,
            num_subs=0,
            num_children=0,
            node_state=[],
            node_parent_child=np.zeros(0, i64),
            node_depth=np.zeros(0, i64),
            node_first_sub=np.zeros(0, i64),
            node_num_subs=np.zeros(0, i64),
            sub_node=np.zeros(0, i64),
            sub_macro=[],
            sub_macro_index=np.zeros(0, i64),
            sub_prior=np.zeros(0),
            sub_policy=np.zeros((0, micro_dim)),
            sub_visits=np.zeros(0, i64),
            sub_value=np.zeros(0),
            sub_best_child=np.zeros(0, i64),
            child_sub=np.zeros(0, i64),
            child_micro=np.zeros((0, micro_dim)),
            child_reward=np.zeros(0),
            child_terminal=np.zeros(0, bool),
            child_value=np.zeros(0),
            child_trial=np.zeros(0, i64),
            child_next_state=[],
            child_next_node=np.zeros(0, i64),
        )

    # --- building -------------------------------------------------------------------
    def add_node(
        self,
        state: Any,
        macros: Sequence[Any],
        prior_q: np.ndarray,
        policy: np.ndarray,
        parent_child: int = NO_PARENT,
    ) -> int:
        """Add a common node with one sub-node per macro; returns the node id.

        Args:
            state: the state ``s``.
            macros: ``Omega(s)``, ``num_macros`` opaque macros.
            prior_q: float ``[num_macros]``, the evaluator's ``Q(s, A)``.
            policy: float ``[num_macros, micro_dim]``, the evaluator's ``pi(s, A)``.
            parent_child: the child whose next state is ``s`` (``NO_PARENT`` for the root).
        """
        num_macros = len(macros)
        prior_q = np.asarray(prior_q, dtype=np.float64)
        policy = np.asarray(policy, dtype=np.float64)
        if prior_q.shape != (num_macros,):
            raise ValueError(f"evaluator q returned shape {prior_q.shape}, want ({num_macros},)")
        if policy.shape != (num_macros, self.micro_dim):
            raise ValueError(
                f"evaluator policy returned shape {policy.shape}, "
                f"want ({num_macros}, {self.micro_dim})"
            )
        if not (np.all(np.isfinite(prior_q)) and np.all(np.isfinite(policy))):
            raise ValueError("evaluator returned non-finite Q values or micros")
        if parent_child != NO_PARENT and not 0 <= parent_child < self.num_children:
            raise IndexError(f"no child {parent_child} to expand")
        node = self.num_nodes
        self._reserve_nodes(node + 1)
        first = self.num_subs
        self._reserve_subs(first + num_macros)
        self.node_state.append(state)
        self.node_parent_child[node] = parent_child
        if parent_child == NO_PARENT:
            self.node_depth[node] = 0
        else:
            self.node_depth[node] = self.node_depth[self.sub_node[self.child_sub[parent_child]]] + 1
            self.child_next_node[parent_child] = node
        self.node_first_sub[node] = first
        self.node_num_subs[node] = num_macros
        rows = slice(first, first + num_macros)
        self.sub_node[rows] = node
        self.sub_macro.extend(macros)
        self.sub_macro_index[rows] = np.arange(num_macros)
        self.sub_prior[rows] = prior_q
        self.sub_policy[rows] = policy
        self.sub_visits[rows] = 0
        self.sub_value[rows] = prior_q
        self.sub_best_child[rows] = NO_CHILD
        self.num_nodes = node + 1
        self.num_subs = first + num_macros
        return node

    def add_child(
        self,
        sub: int,
        micro: np.ndarray,
        reward: float,
        terminal: bool,
        value: float,
        next_state: Any,
        trial: int = NOT_A_TRIAL,
    ) -> int:
        """Record a trial of sub-node ``sub``; updates its visits and value. Returns its id.

        ``value`` is the trial value ``r + gamma * continuation``. The sub-node's value
        becomes the maximum over its children (the first child replaces the prior); on ties
        the earlier child stays the best one.
        """
        if not 0 <= sub < self.num_subs:
            raise IndexError(f"no sub-node {sub}")
        child = self._append_children(
            sub, micro, reward, terminal, value, (next_state,), trial, one=True
        )
        visits = self.sub_visits[sub]
        if visits == 0 or value > self.sub_value[sub]:
            self.sub_value[sub] = value
            self.sub_best_child[sub] = child
        self.sub_visits[sub] = visits + 1
        return child

    def add_children(
        self,
        subs: np.ndarray,
        micros: np.ndarray,
        rewards: np.ndarray,
        terminal: np.ndarray,
        values: Union[np.ndarray, Sequence[float]],
        next_states: Sequence[Any],
        trials: np.ndarray,
    ) -> np.ndarray:
        """``add_child`` for ``B`` trials at once, in row order (the same tree as ``B`` calls).

        subs int ``[B]``, micros ``[B, d]``, rewards float ``[B]``, terminal bool ``[B]``,
        values float ``[B]`` (an array or a sequence of floats), ``B`` next states, trials int
        ``[B]``. Returns the child ids ``[B]``.
        """
        subs = np.asarray(subs, dtype=np.int64)
        b = len(subs)
        bad = subs[(subs < 0) | (subs >= self.num_subs)]
        if len(bad):
            raise IndexError(f"no sub-node {int(bad[0])}")
        if not len(micros) == len(rewards) == len(terminal) == len(values) == len(next_states) == b:
            raise ValueError(
                f"add_children got {b} sub-nodes but {len(micros)} micros, {len(rewards)} "
                f"rewards, {len(terminal)} terminal flags, {len(values)} values and "
                f"{len(next_states)} next states"
            )
        # On Python floats, converted before any row is written (a bad value changes nothing).
        value_list = np.asarray(values, dtype=np.float64).tolist()
        first = self._append_children(subs, micros, rewards, terminal, values, next_states, trials)
        # Sub-node values in row order (max, first child replaces the prior).
        vis, val, best = {}, {}, {}
        for i, (sub, v) in enumerate(zip(subs.tolist(), value_list)):
            if sub not in vis:
                vis[sub] = int(self.sub_visits[sub])
                val[sub] = float(self.sub_value[sub])
                best[sub] = int(self.sub_best_child[sub])
            if vis[sub] == 0 or v > val[sub]:
                val[sub], best[sub] = v, first + i
            vis[sub] += 1
        for sub in vis:
            self.sub_visits[sub] = vis[sub]
            self.sub_value[sub] = val[sub]
            self.sub_best_child[sub] = best[sub]
        return np.arange(first, first + b)

    def _append_children(
        self, subs, micros, rewards, terminal, values, next_states, trials, one=False
    ):
        """Write ``len(next_states)`` new child rows, each field an array over the rows (or,
        with ``one``, the values of a single row); returns the first new id. Sub-nodes are
        not updated."""
        first = self.num_children
        b = len(next_states)
        if first + b > len(self.child_sub):  # rare: capacity doubles when full
            self._reserve_children(first + b)
        # add_child's one row is written by index: a one-row slice costs several times more.
        rows = first if one else slice(first, first + b)
        self.child_sub[rows] = subs
        self.child_micro[rows] = micros
        self.child_reward[rows] = rewards
        self.child_terminal[rows] = terminal
        self.child_value[rows] = values
        self.child_trial[rows] = trials
        self.child_next_node[rows] = UNEXPANDED
        self.child_next_state.extend(next_states)
        self.num_children = first + b
        return first

    def shrink(self) -> "Tree":
        """Trim every array to its count (in place); returns ``self``."""
        counts = {"node": self.num_nodes, "sub": self.num_subs, "child": self.num_children}
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, np.ndarray):  # every array field is node_, sub_ or child_
                count = counts[field.name.split("_", 1)[0]]
                setattr(self, field.name, value[:count].copy())
        return self

    # --- queries --------------------------------------------------------------------
    def subs_of(self, node: int) -> np.ndarray:
        """Sub-node ids of common node ``node``: int ``[num_macros]``, in macro order."""
        first = int(self.node_first_sub[node])
        return np.arange(first, first + int(self.node_num_subs[node]))

    def children_of(self, sub: int) -> np.ndarray:
        """Child ids of sub-node ``sub``, in the order they were added: int ``[N(s, A)]``."""
        return np.flatnonzero(self.child_sub[: self.num_children] == sub)

    def node_values(self, node: int) -> np.ndarray:
        """``Q(s, A)`` of every sub-node of ``node``: float ``[num_macros]``."""
        return self.sub_value[self.subs_of(node)]

    def node_visits(self, node: int) -> np.ndarray:
        """``N(s, A)`` of every sub-node of ``node``: int ``[num_macros]``."""
        return self.sub_visits[self.subs_of(node)]

    def node_value(self, node: int) -> float:
        """Value of common node ``node``: ``max_A Q(s, A)`` (``-inf`` with no macro)."""
        values = self.node_values(node)
        return float(values.max()) if values.size else -np.inf

    # --- capacity -------------------------------------------------------------------
    def _reserve_nodes(self, needed: int) -> None:
        for name in ("node_parent_child", "node_depth", "node_first_sub", "node_num_subs"):
            setattr(self, name, _grow(getattr(self, name), needed))

    def _reserve_subs(self, needed: int) -> None:
        for name in (
            "sub_node",
            "sub_macro_index",
            "sub_prior",
            "sub_policy",
            "sub_visits",
            "sub_value",
            "sub_best_child",
        ):
            setattr(self, name, _grow(getattr(self, name), needed))

    def _reserve_children(self, needed: int) -> None:
        for name in (
            "child_sub",
            "child_micro",
            "child_reward",
            "child_terminal",
            "child_value",
            "child_trial",
            "child_next_node",
        ):
            setattr(self, name, _grow(getattr(self, name), needed))
