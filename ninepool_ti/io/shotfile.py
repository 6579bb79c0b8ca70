"""The JSON shot format of ``ninepool simulate`` and ``ninepool render``, and the results.

Input::

    {"table": "9ft", "shots": [{"id": "s1", "balls": {"cue": [x, y], "1": [x, y], ...},
      "action": {"V0": 2.0, "phi": 90.0, "theta": 0.0, "a": 0.0, "b": 0.0}}]}

Balls not listed are off the table. theta, a and b default to 0. Optional top-level
``"noise": "fastfiz"`` and ``"seed": 3`` perturb every shot (shot k draws from (seed, k)).
Files are UTF-8 JSON; every number in them is finite and at most NUMBER_MAX in size.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from dataclasses import dataclass

import numpy as np

from ninepool_ti.errors import InputError, NinepoolError, brief, names
from ninepool_ti.game import rules
from ninepool_ti.physics import (
    BALL_IDS,
    DEFAULT,
    POCKET_IDS,
    action,
    get_noise,
    is_noisy,
    noise_or_none,
    paths,
    simulate_shots,
    validate,
)
from ninepool_ti.physics.kernels import layout as L
from ninepool_ti.physics.noise import SEED_MAX
from ninepool_ti.physics.table import SIZES

SHOT_FIELDS = ("id", "balls", "action", "context")
CONTEXT_FIELDS = ("break", "push_out", "fouls_in_a_row")
# Larger than any position (m), speed (m/s), angle (degrees) or offset a shot can have, and
# small enough that squares and sums of these numbers stay far from overflow.
NUMBER_MAX = 1e6
_INT_DIGITS_MAX = 30  # longer integer literals are not read (Python refuses > 4300 digits)


@dataclass
class ShotBatch:
    table: str
    ids: list  # [N] shot ids (str)
    balls: np.ndarray  # [N, 10, 2]
    on_table: np.ndarray  # [N, 10] bool
    actions: np.ndarray  # [N, 5]
    raw: list  # the parsed shot dicts
    noise: str | None = None  # execution noise model for every shot ("fastfiz", ...)
    seed: int = 0  # noise seed: shot k draws from (seed, k)
    contexts: list | None = None  # [N] rules.ShotContext from each shot's "context"

    def part(self, lo: int, hi: int) -> "ShotBatch":
        """Shots lo..hi-1 (their noise still draws from (seed, k) with k the index here)."""
        ctx = None if self.contexts is None else self.contexts[lo:hi]
        return ShotBatch(
            self.table,
            self.ids[lo:hi],
            self.balls[lo:hi],
            self.on_table[lo:hi],
            self.actions[lo:hi],
            self.raw[lo:hi],
            self.noise,
            self.seed,
            ctx,
        )


_NUMBER_TYPES = (int, float)  # exact types: bool (an int subclass) is refused
_BALL_INDEX = {b: i for i, b in enumerate(BALL_IDS)}
_SHOT_KEYS = frozenset(SHOT_FIELDS)
_ACTION_KEYS = frozenset(action.FIELDS) | {"cue_ball_id"}  # pooltool's key, "cue" only


def _number(v, sid, fld):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"must be a number, got {brief(v)}", sid, fld)
    if not (abs(v) <= NUMBER_MAX):  # NaN fails too
        raise InputError(
            f"must be a finite number within +-{NUMBER_MAX:g}, got {brief(v)}", sid, fld
        )
    return float(v)


def _flag(v, sid, fld) -> bool:
    if not isinstance(v, bool):
        raise InputError(f"must be true or false, got {brief(v)}", sid, fld)
    return v


def _context(c, sid) -> rules.ShotContext:
    if c is None:
        c = {}
    if not isinstance(c, dict):
        raise InputError(f"must be an object, got {brief(c)}", sid, "context")
    bad = set(c) - set(CONTEXT_FIELDS)
    if bad:
        raise InputError(f"unknown key(s) {names(bad)}", sid, "context")
    fouls = c.get("fouls_in_a_row", 0)
    if isinstance(fouls, bool) or not isinstance(fouls, int) or not 0 <= fouls <= 2:
        raise InputError(
            f"must be 0, 1 or 2 (a third foul ends the game), got {brief(fouls)}",
            sid,
            "context.fouls_in_a_row",
        )
    is_break = _flag(c.get("break", False), sid, "context.break")
    push_out = _flag(c.get("push_out", False), sid, "context.push_out")
    try:
        return rules.ShotContext(
            is_break=is_break,
            push_out=push_out,
            push_out_allowed=push_out,
            fouls_in_a_row=fouls,
        )
    except InputError as e:
        raise InputError(e.message, sid, f"context.{e.field}" if e.field else "context") from None


def parse_shots(doc, table_override=None) -> ShotBatch:
    """Check the structure of a parsed input document and turn it into arrays."""
    if not isinstance(doc, dict):
        raise InputError("the input must be a JSON object with a 'shots' list")
    unknown = set(doc) - {"table", "shots", "noise", "seed"}
    if unknown:
        raise InputError(f"unknown top-level key(s) {names(unknown)}")
    noise = doc.get("noise")
    if noise is not None:
        if not isinstance(noise, str):
            raise InputError(
                f'must be a model name such as "fastfiz", got {brief(noise)}', field="noise"
            )
        try:
            get_noise(noise)
        except NinepoolError as e:
            raise InputError(str(e), field="noise") from None
    seed = doc.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        raise InputError(f"must be an integer in [0, 2^64), got {brief(seed)}", field="seed")
    if "seed" in doc and not is_noisy(noise):  # it would change nothing, silently
        raise InputError(
            'seeds the execution noise, and the file has none: add "noise": "fastfiz" (or drop '
            "the seed)",
            field="seed",
        )
    table = table_override or doc.get("table", "9ft")
    if not isinstance(table, str) or table not in SIZES:
        raise InputError(f"must be one of {sorted(SIZES)}, got {brief(table)}", field="table")
    shots = doc.get("shots")
    if not isinstance(shots, list) or not shots:
        raise InputError("'shots' must be a non-empty list", field="shots")
    n = len(shots)
    balls = np.zeros((n, 10, 2))
    on = np.zeros((n, 10), bool)
    actions = np.zeros((n, 5))
    ids = []
    ctxs = []
    seen = set()
    # Numbers of the right type are gathered as they come and checked for size all at once at
    # the end (a Python check per value was most of the time on 50,000 shots); where that
    # check fails, the first failing value is named as _number names it.
    b_at, b_xy, a_at, a_val = [], [], [], []
    no_context = _context(None, None)
    for k, s in enumerate(shots):
        if not isinstance(s, dict):
            raise InputError(f"each shot must be an object, got {brief(s)}", f"#{k}")
        sid = s.get("id", f"#{k}")
        if (
            isinstance(sid, bool)
            or not isinstance(sid, (str, int))
            or (isinstance(sid, int) and abs(sid) > SEED_MAX)
        ):
            raise InputError(f"must be a string, got {brief(sid)}", f"#{k}", "id")
        sid = str(sid)
        if sid in seen:
            raise InputError("duplicate shot id", sid, "id")
        seen.add(sid)
        ids.append(sid)
        bad = s.keys() - _SHOT_KEYS
        if bad:
            raise InputError(f"unknown key(s) {names(bad)}", sid)
        bd = s.get("balls")
        if not isinstance(bd, dict):
            raise InputError("must be an object mapping ball ids to [x, y]", sid, "balls")
        for b, xy in bd.items():
            i = _BALL_INDEX.get(b)
            if i is None:
                raise InputError("unknown ball id (use cue, 1..9)", sid, f"balls.{b}")
            if not isinstance(xy, (list, tuple)) or len(xy) != 2:
                raise InputError(f"must be [x, y] in metres, got {brief(xy)}", sid, f"balls.{b}")
            x, y = xy
            if type(x) not in _NUMBER_TYPES or type(y) not in _NUMBER_TYPES:
                for v in xy:
                    _number(v, sid, f"balls.{b}")
            b_at.append(10 * k + i)
            b_xy.append(xy)
            on[k, i] = True
        if "cue" not in bd:
            raise InputError("the cue ball must be listed", sid, "balls.cue")
        act = s.get("action")
        if not isinstance(act, dict):
            raise InputError("must be an object with V0 and phi", sid, "action")
        bad = act.keys() - _ACTION_KEYS
        if bad:
            raise InputError(f"unknown key(s) {names(bad)}", sid, "action")
        if act.get("cue_ball_id", "cue") != "cue":  # pooltool's key; only the cue ball is struck
            raise InputError(
                f'must be "cue" (the struck ball is always the cue ball), got '
                f"{brief(act['cue_ball_id'])}",
                sid,
                "action.cue_ball_id",
            )
        for j, f in enumerate(action.FIELDS):
            if f not in act:
                if f in action.REQUIRED:
                    raise InputError("is required", sid, f"action.{f}")
                continue
            v = act[f]
            if type(v) not in _NUMBER_TYPES:
                _number(v, sid, f"action.{f}")
            a_at.append(5 * k + j)
            a_val.append(v)
        c = s.get("context")
        ctxs.append(no_context if c is None else _context(c, sid))
    _numbers_in_range(
        balls.reshape(-1, 2), b_at, b_xy, lambda r: (ids[r // 10], f"balls.{BALL_IDS[r % 10]}")
    )
    _numbers_in_range(
        actions.reshape(-1), a_at, a_val, lambda r: (ids[r // 5], f"action.{action.FIELDS[r % 5]}")
    )
    return ShotBatch(table, ids, balls, on, actions, shots, noise, seed, ctxs)


def _numbers_in_range(out, at, values, field_of) -> None:
    """Write ``values`` (ints and floats, or pairs of them) at rows ``at`` of ``out``,
    refusing as ``_number`` does, and naming the first (``field_of(at[r])`` -> (shot id,
    field)), any beyond +-NUMBER_MAX or not finite."""
    if not at:
        return
    try:
        arr = np.array(values, dtype=np.float64)
    except OverflowError:  # an integer beyond any double (parse_shots called from Python)
        arr = np.array([_finite_or_inf(v) for v in values], dtype=np.float64)
    ok = np.abs(arr) <= NUMBER_MAX  # NaN fails too
    if arr.ndim > 1:
        ok = ok.all(1)
    if not ok.all():
        r = int(np.argmin(ok))
        sid, fld = field_of(at[r])
        for v in values[r] if isinstance(values[r], (list, tuple)) else [values[r]]:
            _number(v, sid, fld)
    out[np.asarray(at)] = arr


def _finite_or_inf(v):
    """float(v), or inf where v is an integer too large for a double (entries or pairs)."""
    if isinstance(v, (list, tuple)):
        return [_finite_or_inf(x) for x in v]
    try:
        return float(v)
    except OverflowError:
        return float("inf")


def _int(text: str):
    if len(text.lstrip("-")) > _INT_DIGITS_MAX:
        raise ValueError(
            f"an integer literal of {len(text.lstrip('-'))} digits (at most {_INT_DIGITS_MAX})"
        )
    return int(text)


def _object(pairs):
    out = dict(pairs)
    if len(out) != len(pairs):
        seen = set()
        dup = next(k for k, _ in pairs if k in seen or seen.add(k))
        raise ValueError(f"duplicate key {brief(dup)}")
    return out


def read_text(path: str, kind: str = "JSON file", error=InputError) -> str:
    """The text of file ``path``, strict UTF-8 (a UTF-8 byte-order mark is allowed); any fault
    is one ``error`` naming the file (``kind``: what the file should be, for the message)."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        raise error(f"no such file: {path}") from None
    except IsADirectoryError:
        raise error(f"{path} is a folder, not a {kind}") from None
    except OSError as e:
        raise error(f"cannot read {path}: {e.strerror}") from None
    if data[:2] in (b"\xff\xfe", b"\xfe\xff") or b"\x00" in data[:4]:
        raise error(f"{path} is UTF-16 or UTF-32 text; save it as UTF-8")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise error(
            f"{path} is not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start})"
        ) from None


def read_json(path: str):
    """The JSON document in file ``path``: strict UTF-8 JSON (``read_text``), no integer
    literal longer than 30 digits, no repeated key in an object (NaN and Infinity are read,
    for the checks that name the field to refuse). Any fault is an InputError naming the
    file."""
    text = read_text(path)
    try:
        return json.loads(text, parse_int=_int, object_pairs_hook=_object)
    except json.JSONDecodeError as e:
        raise InputError(
            f"{path} is not valid JSON: {e.msg} at line {e.lineno} column {e.colno}"
        ) from None
    except RecursionError:
        raise InputError(f"{path} is nested too deeply to be a shot or state file") from None
    except ValueError as e:  # from the hooks above
        raise InputError(f"{path}: {e}") from None


def load_shots(path: str, table_override=None) -> ShotBatch:
    """The shot file ``path`` (see the module docstring), checked; errors name the file."""
    doc = read_json(path)
    try:
        return parse_shots(doc, table_override)
    except InputError as e:
        raise e.in_file(path) from None


def _take(res, idx: np.ndarray):
    """The ``ShotResults`` of shots ``idx`` alone (no trace): per-shot work then costs O(1)
    whatever the batch, where ``res.object_balls_to_rail`` would reduce the whole batch."""
    arrays = {
        f.name: getattr(res, f.name)[idx]
        for f in dataclasses.fields(res)
        if isinstance(getattr(res, f.name), np.ndarray)
    }
    return dataclasses.replace(res, **arrays, trace=None)


def shot_summaries(res, idx=None) -> list:
    """The JSON summaries of shots ``idx`` (default all) of ``ShotResults`` ``res``, each what
    ``shot_summary`` gives, in one pass over the arrays (what ``simulate`` writes)."""
    idx = np.arange(len(res)) if idx is None else np.asarray(idx, dtype=np.int64).reshape(-1)
    r = _take(res, idx)
    first = r.first_hit.tolist()
    on = r.on_table.tolist()
    xy = np.round(r.final_xy, 6).tolist()
    hits = r.cushion_hits.tolist()
    to_rail = r.object_balls_to_rail.tolist()
    rail = r.any_rail_after_contact.tolist()
    events = r.n_events.tolist()
    t_total = np.round(r.t_total, 6).tolist()
    # Pocketed balls of every shot in time order (ties by ball), as ShotResults.pocketed.
    pocketed = [[] for _ in range(len(idx))]
    rows, balls = np.nonzero(r.pocket >= 0)
    order = np.lexsort((balls, r.pocket_time[rows, balls], rows))
    rows, balls = rows[order], balls[order]
    pockets = r.pocket[rows, balls].tolist()
    times = np.round(r.pocket_time[rows, balls], 6).tolist()
    for k, b, p, t in zip(rows.tolist(), balls.tolist(), pockets, times):
        pocketed[k].append({"ball": BALL_IDS[b], "pocket": POCKET_IDS[p], "t": t})
    return [
        {
            "first_ball_hit": BALL_IDS[first[k]] if first[k] >= 0 else None,
            "pocketed": pocketed[k],
            "final": {BALL_IDS[b]: xy[k][b] for b in range(L.NB) if on[k][b]},
            "cushion_hits": {BALL_IDS[b]: hits[k][b] for b in range(L.NB) if hits[k][b] > 0},
            "rail_after_first_contact": rail[k],
            "object_balls_to_rail": to_rail[k],
            "n_events": events[k],
            "t_total": t_total[k],
        }
        for k in range(len(idx))
    ]


def shot_summary(res, n: int) -> dict:
    """The JSON summary of shot ``n`` of ``ShotResults`` ``res`` (what ``simulate`` writes)."""
    return shot_summaries(res, [n])[0]


def contexts(batch: ShotBatch) -> list:
    """The ``rules.ShotContext`` of each shot from its optional ``context`` object."""
    if batch.contexts is not None:
        return batch.contexts
    return [_context(shot.get("context"), sid) for sid, shot in zip(batch.ids, batch.raw)]


def check_rules(batch: ShotBatch) -> None:
    """Refuse a batch that ``--rules nine-ball`` cannot judge (before simulating it)."""
    contexts(batch)
    has_object = batch.on_table[:, 1:].any(1)
    if not has_object.all():
        k = int(np.argmin(has_object))
        raise InputError(
            "--rules nine-ball needs an object ball on the table", batch.ids[k], "balls"
        )


def rule_contexts(batch: ShotBatch) -> list:
    """The contexts of ``--rules nine-ball``, checked before any shot runs: every shot needs
    an object ball on the table (``check_rules``)."""
    check_rules(batch)
    return contexts(batch)


def verdicts(batch: ShotBatch, res, first: int = 0, ctxs=None) -> list:
    """The WPA verdict of each shot (``--rules nine-ball``); shot j of ``res`` is shot
    ``first + j`` of the file, ``ctxs`` its ``rule_contexts`` (found here when None)."""
    ctxs = rule_contexts(batch) if ctxs is None else ctxs
    rows = slice(first, first + len(res))
    return rules.judge_batch(res, batch.on_table[rows], ctxs[rows])


def result_records(
    batch: ShotBatch, res, judged=None, trace_step: float | None = None, first: int = 0
) -> list:
    """One JSON record per shot: its id and summary, then the verdict (``judged``), the
    action played under noise, ``truncated`` and the sampled trace where they apply.
    Shot j of ``res`` is shot ``first + j`` of the file."""
    out = shot_summaries(res)
    noisy = is_noisy(batch.noise)
    played = np.round(res.actions, 6).tolist() if noisy else None
    truncated = res.truncated.tolist()
    for j, summary in enumerate(out):
        k = first + j
        r = {"id": batch.ids[k], **summary}
        if judged is not None:
            r["verdict"] = judged[j].to_dict()
        if noisy:
            r["action_played"] = dict(zip(action.FIELDS, played[j]))
        if truncated[j]:
            r["truncated"] = True
        if trace_step is not None:
            ps = paths(res.trace, j, res.params, step=trace_step)
            r["trace"] = {
                BALL_IDS[b]: [[round(float(x), 5), round(float(y), 5)] for x, y in p]
                for b, p in enumerate(ps)
                if len(p) and batch.on_table[k, b]
            }
        out[j] = r
    return out


def run_shots(batch: ShotBatch, table, rows=None, *, trace=False, validate_input=True):
    """``simulate_shots`` on the file's shots ``rows`` (default all) under the file's
    ``noise`` and ``seed``: shot k of the file draws its noise from (seed, k) whichever shots
    run with it, so ``render`` of one shot draws the path ``simulate`` of the file gives."""
    rows = np.arange(len(batch.ids)) if rows is None else np.asarray(rows, dtype=np.int64)
    return simulate_shots(
        batch.balls[rows],
        batch.on_table[rows],
        batch.actions[rows],
        noise=noise_or_none(batch.noise),
        seed=batch.seed,
        shot_index=rows,
        table=table,
        trace=trace,
        ids=[batch.ids[k] for k in rows],
        validate_input=validate_input,
    )


CHUNK = 8192  # shots per kernel launch in ``simulate_file`` (the progress bar's step)
TRACE_CHUNK = 128  # with traces: a trace holds ~1.3 MB per shot


def simulate_file(
    batch: ShotBatch,
    table,
    *,
    judge: bool = False,
    trace_step: float | None = None,
    progress: bool = False,
) -> list:
    """The result records of every shot of ``batch`` (what ``ninepool simulate`` writes).

    Checks every shot first (nothing runs on bad input), then simulates in launches of
    ``CHUNK`` shots (``TRACE_CHUNK`` with traces) so memory stays bounded and a progress
    bar (``progress``: tqdm on stderr) can move; each shot's result does not depend on the
    launch it ran in. ``judge`` adds the nine-ball verdicts, ``trace_step`` the sampled paths.
    """
    validate(batch.balls, batch.on_table, batch.actions, table, DEFAULT, batch.ids)
    ctxs = rule_contexts(batch) if judge else None
    n = len(batch.ids)
    step = CHUNK if trace_step is None else TRACE_CHUNK
    bar = None
    if progress:
        from tqdm import tqdm  # optional heavy dependency: loaded only for a progress bar

        bar = tqdm(total=n, desc="simulate", unit="shot", leave=False, file=sys.stderr)
    out = []
    try:
        for first in range(0, n, step):
            rows = np.arange(first, min(first + step, n))
            res = run_shots(batch, table, rows, trace=trace_step is not None, validate_input=False)
            judged = verdicts(batch, res, first, ctxs) if judge else None
            out += result_records(batch, res, judged, trace_step, first)
            if bar is not None:
                bar.update(len(rows))
    finally:
        if bar is not None:
            bar.close()
    return out
