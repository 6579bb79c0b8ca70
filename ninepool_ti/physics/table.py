"""Table geometry (numpy): cushion segments, pocket jaws, pockets, spots and the kitchen.

Frame (the same as pooltool): origin at the corner of the playing surface at the
cushion-nose lines, x across the table (0..w), y along it (0..l); the break is played from
behind the head string y = l/4 and the rack's apex sits on the foot spot (w/2, 3l/4).
Pocket ids: lb (0,0), rb (w,0), lc (0,l/2), rc (w,l/2), lt (0,l), rt (w,l).

The 9-ft geometry is pooltool 0.6.0's default table, read from ``data/table_9ft.json`` (copied
from the reference shots so that both simulators see the same cushions). Other sizes keep the
same pocket cuts: each point is re-anchored to its corner or side pocket.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ninepool_ti.errors import InputError

POCKET_IDS = ("lb", "rb", "lc", "rc", "lt", "rt")
BALL_IDS = ("cue", "1", "2", "3", "4", "5", "6", "7", "8", "9")
# Playing-surface sizes (m) between cushion noses: WPA 9-ft 100 x 50 in, 7-ft (bar box) 78 x 39 in.
SIZES = {"9ft": (1.27, 2.54), "7ft": (0.9906, 1.9812)}


@dataclass(frozen=True)
class Table:
    """Geometry arrays the kernel reads; all in metres."""

    name: str
    w: float
    l: float
    linear: np.ndarray  # [n_linear, 4] segment end points (x1, y1, x2, y2) of cushion noses
    linear_ids: tuple  # pooltool segment ids, for reference
    jaws: np.ndarray  # [n_jaws, 3] circular jaw arcs (cx, cy, radius)
    jaw_ids: tuple
    pockets: np.ndarray  # [6, 3] pocket circles (cx, cy, radius) in POCKET_IDS order
    cushion_height: float
    cushion_width: float

    @property
    def head_string(self) -> float:
        return self.l / 4.0

    @property
    def foot_spot(self) -> np.ndarray:
        return np.array([self.w / 2.0, 3.0 * self.l / 4.0])

    @property
    def head_spot(self) -> np.ndarray:
        return np.array([self.w / 2.0, self.l / 4.0])

    def kernel_arrays(self):
        """Contiguous float64 copies for the kernel: (linear, jaws, pockets)."""
        return (
            np.ascontiguousarray(self.linear, dtype=np.float64),
            np.ascontiguousarray(self.jaws, dtype=np.float64),
            np.ascontiguousarray(self.pockets, dtype=np.float64),
        )

    def kernel_env(self, head, key=None, dtype=np.float64) -> np.ndarray:
        """A kernel's flat ``env`` vector: ``head`` (its constants: a vector, or a callable
        making one), the number of noses and of jaws, then the noses (x1, y1, x2, y2), jaws
        (x, y, r), pockets (x, y, r), the noses' cloth sides (``nose_sides``) and their unit
        directions and lengths (``nose_frames``), in ``dtype`` (the kernel's float type). Built
        once per ``key`` and dtype (default key: ``tuple(head)``; a callable ``head`` needs one)
        and kept on the table, which is frozen; do not write into the result."""
        if key is None and callable(head):
            raise TypeError("kernel_env needs a key when head is a callable")
        cache = self.__dict__.setdefault("_kernel_env", {})
        key = (tuple(head) if key is None else key, np.dtype(dtype).str)
        env = cache.get(key)
        if env is None:
            lin, jaw, pk = self.kernel_arrays()
            values = head() if callable(head) else head
            head_table = np.concatenate(
                [
                    np.asarray(values, np.float64),
                    [len(lin), len(jaw)],
                    lin.ravel(),
                    jaw.ravel(),
                    pk.ravel(),
                    self.nose_sides,
                ]
            ).astype(dtype)
            env = cache[key] = np.concatenate([head_table, self.nose_frames(dtype).ravel()])
        return env

    def nose_frames(self, dtype=np.float64) -> np.ndarray:
        """[n_linear, 3] each nose's unit direction (x1, y1) -> (x2, y2) and its length, in the
        physics kernel's own arithmetic and precision (``dtype``; length sqrt(dx dx + dy dy),
        direction (dx, dy) / length): the same bits as working them out in the kernel, once
        per table instead of at every scan."""
        lin = np.ascontiguousarray(self.linear, dtype=dtype)
        dx, dy = lin[:, 2] - lin[:, 0], lin[:, 3] - lin[:, 1]
        ln = np.sqrt(dx * dx + dy * dy)
        return np.stack([dx / ln, dy / ln, ln], 1)

    # ----- the playing area -------------------------------------------------------------
    def _outline_cache(self):
        cache = self.__dict__.setdefault("_outline", {})
        if not cache:
            cache["polygon"], cache["sides"] = trace_outline(self.linear, self.jaws, self.pockets)
        return cache

    @property
    def outline(self) -> np.ndarray:
        """[K, 2] the cloth's outline, counter-clockwise (see ``trace_outline``)."""
        return self._outline_cache()["polygon"]

    @property
    def nose_sides(self) -> np.ndarray:
        """[n_linear] +1 where the cloth lies left of a nose going (x1, y1) -> (x2, y2), else -1.

        A ball meets a nose only from this side (the kernel reads it from ``kernel_env``)."""
        return self._outline_cache()["sides"]

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        """Distance from ball centres ``xy`` [..., 2] to the nearest cushion nose or jaw (m)."""
        xy = np.asarray(xy, dtype=np.float64)
        p1, p2 = self.linear[:, :2], self.linear[:, 2:]
        d = p2 - p1
        rel = xy[..., None, :] - p1
        s = np.clip((rel * d).sum(-1) / (d * d).sum(-1), 0.0, 1.0)
        near = p1 + s[..., None] * d
        dl = np.linalg.norm(xy[..., None, :] - near, axis=-1).min(-1)
        dj = (np.linalg.norm(xy[..., None, :] - self.jaws[:, :2], axis=-1) - self.jaws[:, 2]).min(
            -1
        )
        return np.minimum(dl, dj)

    def in_pocket(self, xy: np.ndarray) -> np.ndarray:
        """True where a ball centre lies inside a pocket circle (it would drop at once)."""
        xy = np.asarray(xy, dtype=np.float64)
        dist = np.linalg.norm(xy[..., None, :] - self.pockets[:, :2], axis=-1)
        return (dist < self.pockets[:, 2]).any(-1)

    def inside_outline(self, xy: np.ndarray) -> np.ndarray:
        """True where ``xy`` [..., 2] lies inside the outline (even-odd rule)."""
        xy = np.asarray(xy, dtype=np.float64)
        a = self.outline
        b = np.roll(a, -1, axis=0)
        x, y = xy[..., 0:1], xy[..., 1:2]
        crosses = (a[:, 1] > y) != (b[:, 1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
        return (crosses & (x < xc)).sum(-1) % 2 == 1

    def placement(self, xy: np.ndarray, clearance: float, tol: float = 1e-9) -> np.ndarray:
        """Where a ball centre ``xy`` [..., 2] can rest: int8 codes, 0 ``PLACE_OK``, else
        ``PLACE_OFF`` (outside the outline: behind a cushion or a pocket), ``PLACE_CUSHION``
        (nearer than ``clearance`` less ``tol`` to a nose or jaw) or ``PLACE_POCKET`` (its centre
        inside a pocket circle, where it drops).

        ``clearance`` is the horizontal centre-to-nose distance at contact
        (``PhysicsParams.cushion_clearance``; R for pooltool's geometry). The cloth is the
        inside of the outline; the pocket mouths are cloth up to the pocket circles.
        """
        xy = np.asarray(xy, dtype=np.float64)
        x, y = xy[..., 0], xy[..., 1]
        c = clearance - tol
        code = np.zeros(xy.shape[:-1], np.int8)
        # The nose rectangle shrunk by the clearance is clear of every nose, jaw and pocket on
        # these tables (tests/physics/test_table.py checks it): only the rest needs the test.
        edge = ~((x >= c) & (x <= self.w - c) & (y >= c) & (y <= self.l - c))
        lo, hi = self.outline.min(0), self.outline.max(0)
        box = (x > lo[0]) & (x < hi[0]) & (y > lo[1]) & (y < hi[1])
        code[~box] = PLACE_OFF  # (no arithmetic on far-off or huge coordinates)
        edge &= box
        if edge.any():
            p = xy[edge]
            sub = np.zeros(len(p), np.int8)
            sub[self.clearance(p) < c] = PLACE_CUSHION
            sub[self.in_pocket(p)] = PLACE_POCKET
            sub[~self.inside_outline(p)] = PLACE_OFF
            code[edge] = sub
        return code

    def on_cloth(self, xy: np.ndarray, R: float, tol: float = 1e-9) -> np.ndarray:
        """True where a ball can rest with its centre at ``xy`` [..., 2], at least ``R`` (less
        ``tol``) from every nose and jaw (``placement`` == PLACE_OK)."""
        return self.placement(xy, R, tol) == PLACE_OK


PLACE_OK, PLACE_OFF, PLACE_CUSHION, PLACE_POCKET = 0, 1, 2, 3
PLACE_MESSAGES = {
    PLACE_OFF: "ball is off the playing area (behind a cushion or a pocket)",
    PLACE_CUSHION: "ball is inside a cushion (nearer to a nose or jaw than a touching ball)",
    PLACE_POCKET: "ball is over a pocket (its centre inside the pocket circle)",
}


def trace_outline(linear: np.ndarray, jaws: np.ndarray, pockets: np.ndarray, tol: float = 1e-6):
    """The cloth's outline polygon and the cloth side of every nose.

    Going round the table the noses follow one another: two noses that end on the same jaw
    circle are joined there (by the chord; a ball centre near it is within a jaw's reach anyway),
    and the two pocket walls whose other ends lie nearest a pocket are joined through the
    pocket's centre (the ball drops before it gets behind the pocket). Returns the polygon
    [K, 2], counter-clockwise, and [n_linear] sides: +1 where the cloth lies left of (x1, y1) ->
    (x2, y2). Raises ValueError for a table whose noses do not close up this way.
    """
    ends = linear.reshape(-1, 2, 2)  # [n, end, xy]
    n = len(ends)
    partner = {}  # (seg, end) -> (seg, end, pocket index or -1)
    on_jaw = {}
    for k in range(n):
        for e in range(2):
            d = np.abs(np.linalg.norm(ends[k, e] - jaws[:, :2], axis=1) - jaws[:, 2])
            j = int(np.argmin(d)) if len(jaws) else -1
            if j >= 0 and d[j] <= tol:
                on_jaw.setdefault(("jaw", j), []).append((k, e))
            else:
                q = int(np.argmin(np.linalg.norm(ends[k, e] - pockets[:, :2], axis=1)))
                on_jaw.setdefault(("pocket", q), []).append((k, e))
    for (kind, q), members in on_jaw.items():
        if len(members) != 2:
            raise ValueError(f"{kind} {q} joins {len(members)} nose ends, not 2")
        (k1, e1), (k2, e2) = members
        via = q if kind == "pocket" else -1
        partner[(k1, e1)] = (k2, e2, via)
        partner[(k2, e2)] = (k1, e1, via)
    poly, forward = [], np.zeros(n)
    k, e = 0, 0
    for _ in range(n):
        if forward[k] != 0:
            break
        forward[k] = 1.0 if e == 0 else -1.0
        poly += [ends[k, e], ends[k, 1 - e]]
        k, e, via = partner[(k, 1 - e)]
        if via >= 0:
            poly.append(pockets[via, :2])
    if (forward == 0).any() or (k, e) != (0, 0):
        raise ValueError("the cushion noses do not form one closed outline")
    poly = np.array(poly)
    nxt = np.roll(poly, -1, axis=0)
    area = 0.5 * (poly[:, 0] * nxt[:, 1] - nxt[:, 0] * poly[:, 1]).sum()
    if area < 0:
        return poly[::-1].copy(), -forward
    return poly, forward


def _load_9ft() -> dict:
    with resources.files("ninepool_ti.physics").joinpath("data/table_9ft.json").open() as f:
        return json.load(f)


def _anchor(p, w, l):
    """The corner or side-pocket anchor nearest to point p on a table (w, l)."""
    ax = 0.0 if p[0] < w / 2 else w
    cands = [(ax, 0.0), (ax, l / 2), (ax, l)]
    return min(cands, key=lambda c: (p[0] - c[0]) ** 2 + (p[1] - c[1]) ** 2)


def make_table(name: str = "9ft") -> Table:
    """A preset table: "9ft" (pooltool's default, exactly) or "7ft" (same pocket cuts).

    Made once per process and name (reading the geometry file and tracing the playing area
    cost about a millisecond, once per call before): the same frozen Table, read-only arrays,
    every time."""
    if not isinstance(name, str) or name not in SIZES:
        raise InputError(f"unknown table {name!r}; choose one of {sorted(SIZES)}", field="table")
    return _preset(name)


def as_table(table) -> Table:
    """What the API takes for a table: a Table, a preset's name ("9ft", "7ft") or None (the
    9 ft table); anything else is an InputError naming ``table``."""
    if table is None:
        return make_table("9ft")
    if isinstance(table, str):
        return make_table(table)
    if not isinstance(table, Table):
        raise InputError(f"table must be a Table or '9ft'/'7ft', not {table!r}", field="table")
    return table


@functools.lru_cache(maxsize=None)
def _preset(name: str) -> Table:
    raw = _load_9ft()
    w0, l0 = raw["w"], raw["l"]
    w, l = SIZES[name]

    def move(p):
        ax, ay = _anchor(p, w0, l0)
        bx = 0.0 if ax == 0.0 else w
        by = {0.0: 0.0, l0 / 2: l / 2, l0: l}[ay]
        return (p[0] - ax + bx, p[1] - ay + by)

    lin_ids = tuple(sorted(raw["linear"], key=int))
    linear = []
    for k in lin_ids:
        (a, b) = raw["linear"][k]
        if name == "9ft":
            linear.append((*a, *b))
            continue
        # Rails run between two anchors: move each end with its own anchor.
        linear.append((*move(a), *move(b)))
    jaw_ids = tuple(sorted(raw["jaws"], key=lambda s: int(s[:-1])))
    jaws = []
    for k in jaw_ids:
        c = raw["jaws"][k]["center"]
        c = c if name == "9ft" else move(c)
        jaws.append((*c, raw["jaws"][k]["radius"]))
    pockets = []
    for k in POCKET_IDS:
        c = raw["pockets"][k]["center"]
        c = c if name == "9ft" else move(c)
        pockets.append((*c, raw["pockets"][k]["radius"]))
    arrays = [np.array(a, dtype=np.float64) for a in (linear, jaws, pockets)]
    for a in arrays:
        a.setflags(write=False)
    table = Table(
        name=name,
        w=w,
        l=l,
        linear=arrays[0],
        linear_ids=lin_ids,
        jaws=arrays[1],
        jaw_ids=jaw_ids,
        pockets=arrays[2],
        cushion_height=raw["cushion_height"],
        cushion_width=raw["cushion_width"],
    )
    table._outline_cache()  # traced once here, not on a first use in a hot loop
    return table
