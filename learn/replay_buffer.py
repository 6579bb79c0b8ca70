"""The replay: the latest N (s_t, A_t, a_t, r_t, s_{t+1}, terminal) tuples, stored compactly.

The paper trains on "the latest 200,000 (s_t, A_t, a_t, R_t) tuples" of a simulated data queue
(SIV); ``ReplayBuffer`` is that queue: a ring buffer of numpy arrays (one array per field, a
row per tuple) that overwrites its oldest rows once full.

A row holds the state (balls float32 [10, 2], on_table bool [10]), the macro A_t as a compact
record (its path padded to ``MAX_POINTS`` points plus its scalars, enough to rebuild the
``Macro`` for feature rendering), the planner's chosen micro a_t (the target of l_a), the
physics default micro of that macro (the residual policy's base), the reward, the next state,
the terminal flag, a ``tuple_id`` (0, 1, 2, ... in order of arrival, never reused) and the
caller's ``game_id``.

Precision: positions, paths, micros and the macro's cut / distances / difficulty are float32
(far finer than the 1.2 cm pixels of the planes); the aim ``phi`` is kept in float64.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Mapping, Optional, Sequence

import numpy as np

from ninepool_ti.game.omega import KINDS, MAX_POINTS, Macro

N_BALLS = 10
N_MICRO = 5

# field -> (dtype, per-row shape); the row axis comes first in every stored array.
FIELDS: Dict[str, tuple] = {
    "balls": (np.float32, (N_BALLS, 2)),  # s_t ball centres (m)
    "on_table": (np.bool_, (N_BALLS,)),  # s_t balls on the table
    "path": (np.float32, (MAX_POINTS, 2)),  # A_t polyline, zero-padded after n_points
    "n_points": (np.int8, ()),  # points of the path in use (1..MAX_POINTS)
    "kind": (np.int8, ()),  # index into ninepool_ti.omega.macro.KINDS
    "pocket": (np.int8, ()),  # pocket index, -1 for safe hits
    "target": (np.int8, ()),  # the ball on (first ball to hit)
    "via": (np.int8, ()),  # the ball that drops in a combo, else -1
    "phi": (np.float64, ()),  # cue aim (deg)
    "cut": (np.float32, ()),  # cut angle (deg)
    "d_cue": (np.float32, ()),  # cue-ball travel to contact (m)
    "d_obj": (np.float32, ()),  # object-ball travel to the pocket (m)
    "difficulty": (np.float32, ()),  # the macro's difficulty score
    "speed": (np.float32, ()),  # a sweep macro's stick speed (m/s), else 0
    "micro": (np.float32, (N_MICRO,)),  # a_t, the planner's chosen micro (target of l_a)
    "default_micro": (np.float32, (N_MICRO,)),  # physics default micro of A_t
    "reward": (np.float32, ()),  # r_t
    "next_balls": (np.float32, (N_BALLS, 2)),  # s_{t+1} ball centres
    "next_on_table": (np.bool_, (N_BALLS,)),  # s_{t+1} balls on the table
    "terminal": (np.bool_, ()),  # no bootstrap from s_{t+1}
    "tuple_id": (np.int64, ()),  # arrival order, assigned by the buffer
    "game_id": (np.int64, ()),  # the caller's game number (-1 when unknown)
}
MACRO_FIELDS = (
    "path",
    "n_points",
    "kind",
    "pocket",
    "target",
    "via",
    "phi",
    "cut",
    "d_cue",
    "d_obj",
    "difficulty",
    "speed",
)


def macro_to_record(m: Macro) -> dict:
    """The compact record of a macro: {"path": float32 [MAX_POINTS, 2] (zero-padded),
    "n_points", "kind" (code into KINDS), "pocket", "target", "via", "phi", "cut", "d_cue",
    "d_obj", "difficulty", "speed"}."""
    p = np.asarray(m.path, dtype=np.float64).reshape(-1, 2)
    k = len(p)
    if not 1 <= k <= MAX_POINTS:
        raise ValueError(f"a macro path needs 1..{MAX_POINTS} points, got {k}")
    if m.kind not in KINDS:
        raise ValueError(f"unknown macro kind {m.kind!r} (known: {KINDS})")
    path = np.zeros((MAX_POINTS, 2), np.float32)
    path[:k] = p
    return {
        "path": path,
        "n_points": k,
        "kind": KINDS.index(m.kind),
        "pocket": int(m.pocket),
        "target": int(m.target),
        "via": int(m.via),
        "phi": float(m.phi),
        "cut": float(m.cut),
        "d_cue": float(m.d_cue),
        "d_obj": float(m.d_obj),
        "difficulty": float(m.difficulty),
        "speed": float(m.speed),
    }


def record_to_macro(rec: Mapping) -> Macro:
    """The ``Macro`` of a record (``macro_to_record``'s dict or one row of a ``Batch``)."""
    k = int(rec["n_points"])
    return Macro(
        kind=KINDS[int(rec["kind"])],
        pocket=int(rec["pocket"]),
        phi=float(rec["phi"]),
        cut=float(rec["cut"]),
        d_cue=float(rec["d_cue"]),
        d_obj=float(rec["d_obj"]),
        difficulty=float(rec["difficulty"]),
        path=np.asarray(rec["path"], dtype=np.float64)[:k].copy(),
        target=int(rec["target"]),
        via=int(rec["via"]),
        speed=float(rec["speed"]),
    )


@dataclass
class Transition:
    """One tuple (s_t, A_t, a_t, r_t, s_{t+1}, terminal), the unit of ``ReplayBuffer.add``."""

    balls: np.ndarray  # [10, 2] s_t
    on_table: np.ndarray  # [10] bool
    macro: Macro  # A_t
    micro: np.ndarray  # [5] a_t, the planner's chosen micro
    reward: float  # r_t
    next_balls: np.ndarray  # [10, 2] s_{t+1}
    next_on_table: np.ndarray  # [10] bool
    terminal: bool
    default_micro: Optional[np.ndarray] = None  # [5]; None -> zeros
    game_id: int = -1


def _empty(n: int) -> Dict[str, np.ndarray]:
    return {k: np.zeros((n, *shape), dtype) for k, (dtype, shape) in FIELDS.items()}


def stack_transitions(transitions: Sequence[Transition]) -> Dict[str, np.ndarray]:
    """The field arrays (``FIELDS``) of a list of transitions; ``tuple_id`` is -1."""
    n = len(transitions)
    out = _empty(n)
    out["tuple_id"][:] = -1
    for i, t in enumerate(transitions):
        out["balls"][i] = t.balls
        out["on_table"][i] = t.on_table
        for k, v in macro_to_record(t.macro).items():
            out[k][i] = v
        out["micro"][i] = t.micro
        if t.default_micro is not None:
            out["default_micro"][i] = t.default_micro
        out["reward"][i] = t.reward
        out["next_balls"][i] = t.next_balls
        out["next_on_table"][i] = t.next_on_table
        out["terminal"][i] = bool(t.terminal)
        out["game_id"][i] = t.game_id
    return out


class Batch:
    """A batch of tuples: one numpy array per field of ``FIELDS`` (row axis first), read as
    attributes (``batch.balls`` [B, 10, 2], ``batch.reward`` [B], ...)."""

    def __init__(self, arrays: Mapping[str, np.ndarray]):
        missing = [k for k in FIELDS if k not in arrays]
        if missing:
            raise ValueError(f"Batch is missing fields {missing}")
        self.arrays = {k: np.asarray(arrays[k]) for k in FIELDS}
        n = {len(v) for v in self.arrays.values()}
        if len(n) != 1:
            raise ValueError("Batch fields differ in length")

    @classmethod
    def from_transitions(cls, transitions: Sequence[Transition]) -> "Batch":
        return cls(stack_transitions(transitions))

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get("arrays")
        if arrays is not None and name in arrays:
            return arrays[name]
        raise AttributeError(name)

    def __len__(self) -> int:
        return len(self.arrays["reward"])

    def macros(self) -> List[Macro]:
        """The macros A_t of the rows, rebuilt as ``Macro`` objects."""
        cols = [self.arrays[k] for k in MACRO_FIELDS]
        return [record_to_macro(dict(zip(MACRO_FIELDS, row))) for row in zip(*cols)]


class ReplayBuffer:
    """Ring buffer of the latest ``capacity`` tuples (the paper keeps 200,000).

    Storage: ``self.data[field]`` [capacity, ...] per ``FIELDS``; row ``tuple_id % capacity``
    holds tuple ``tuple_id`` while it is among the latest ``capacity``."""

    def __init__(self, capacity: int = 200_000):
        if capacity < 1:
            raise ValueError("ReplayBuffer capacity must be >= 1")
        self.capacity = int(capacity)
        self.data = _empty(self.capacity)
        self.total_added = 0  # tuples ever added; the next tuple_id
        self.size = 0  # tuples stored: ids total_added - size .. total_added - 1

    def __len__(self) -> int:
        return self.size

    def add(self, transitions: Sequence[Transition]) -> np.ndarray:
        """Append transitions; returns their tuple ids (int64 [n])."""
        if isinstance(transitions, Transition):
            transitions = [transitions]
        return self.add_batch(stack_transitions(transitions))

    def add_batch(self, arrays: Mapping[str, np.ndarray]) -> np.ndarray:
        """Append n tuples given as field arrays [n, ...] (every field of ``FIELDS`` except
        ``tuple_id``, which the buffer assigns; ``default_micro`` and ``game_id`` may be
        absent: zeros / -1). Returns the assigned tuple ids (int64 [n])."""
        need = [k for k in FIELDS if k not in ("tuple_id", "default_micro", "game_id")]
        missing = [k for k in need if k not in arrays]
        if missing:
            raise ValueError(f"add_batch is missing fields {missing}")
        n = len(arrays["reward"])
        ids = np.arange(self.total_added, self.total_added + n, dtype=np.int64)
        keep = slice(max(0, n - self.capacity), n)  # only the latest capacity rows survive
        rows = ids[keep] % self.capacity
        for k, (dtype, shape) in FIELDS.items():
            if k == "tuple_id":
                v = ids
            elif k not in arrays:
                v = np.full((n, *shape), -1 if k == "game_id" else 0, dtype)
            else:
                v = np.asarray(arrays[k])
                if v.shape != (n, *shape):
                    raise ValueError(f"field {k} must be [{n}, {shape}], got {v.shape}")
            self.data[k][rows] = v[keep]
        self.total_added += n
        self.size = min(self.size + n, self.capacity)
        return ids

    def _order(self) -> np.ndarray:
        """Rows of the stored tuples, oldest first."""
        return np.arange(self.total_added - self.size, self.total_added) % self.capacity

    def sample(self, batch: int, rng: np.random.Generator, replace: bool = True) -> Batch:
        """``batch`` stored tuples drawn uniformly (with replacement unless ``replace=False``)."""
        n = len(self)
        if n == 0:
            raise ValueError("cannot sample from an empty ReplayBuffer")
        if replace:
            rows = rng.integers(0, n, size=batch)
        else:
            rows = rng.choice(n, size=batch, replace=False)
        return self.rows(rows)

    def rows(self, rows) -> Batch:
        """A ``Batch`` of the given storage rows."""
        rows = np.asarray(rows, dtype=np.int64)
        return Batch({k: v[rows] for k, v in self.data.items()})

    def latest(self, n: int) -> Batch:
        """The ``n`` most recent tuples (fewer if fewer are stored), oldest first."""
        return self.rows(self._order()[max(0, len(self) - n) :])

    def state_dict(self) -> Dict[str, np.ndarray]:
        """numpy arrays only (``np.savez``-able): the stored rows oldest first, plus 0-d
        ``capacity`` and ``total_added``."""
        order = self._order()
        d = {k: v[order].copy() for k, v in self.data.items()}
        d["capacity"] = np.array(self.capacity, np.int64)
        d["total_added"] = np.array(self.total_added, np.int64)
        return d

    def load_state_dict(self, d: Mapping[str, np.ndarray]) -> None:
        """Restore from ``state_dict`` output. This buffer keeps its own capacity: if it is
        smaller than the saved number of tuples, only the latest are kept."""
        total = int(np.asarray(d["total_added"]))
        all_ids = np.asarray(d["tuple_id"], np.int64)
        n = len(all_ids)
        if n and not np.array_equal(all_ids, np.arange(total - n, total)):
            raise ValueError("replay state is inconsistent: tuple ids are not the latest ones")
        keep = slice(max(0, n - self.capacity), n)
        rows = all_ids[keep] % self.capacity
        self.data = _empty(self.capacity)
        for k in FIELDS:
            if k == "speed" and k not in d:
                continue  # a replay saved before sweep macros: all zeros
            self.data[k][rows] = np.asarray(d[k])[keep]
        self.total_added = total
        self.size = len(rows)
