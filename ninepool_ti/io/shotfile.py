"""The JSON shot format of ``ninepool simulate`` and ``ninepool render``, and the results.

Input::

    {"table": "9ft", "shots": [{"id": "s1", "balls": {"cue": [x, y], "1": [x, y], ...},
      "action": {"V0": 2.0, "phi": 90.0, "theta": 0.0, "a": 0.0, "b": 0.0}}]}

Balls not listed are off the table. theta, a and b default to 0. Optional top-level
``"noise": "fastfiz"`` and ``"seed": 3`` perturb every shot (shot k draws from (seed, k)).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from ninepool_ti.errors import InputError
from ninepool_ti.game import rules
from ninepool_ti.physics import BALL_IDS, POCKET_IDS, action, is_noisy, paths
from ninepool_ti.physics.kernels import layout as L

SHOT_FIELDS = ("id", "balls", "action", "context")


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


def _number(v, sid, fld):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"must be a number, got {json.dumps(v)}", sid, fld)
    if not math.isfinite(v):
        raise InputError("must be finite", sid, fld)
    return float(v)


def parse_shots(doc, table_override=None) -> ShotBatch:
    """Check the structure of a parsed input document and turn it into arrays."""
    if not isinstance(doc, dict):
        raise InputError("the input must be a JSON object with a 'shots' list")
    unknown = set(doc) - {"table", "shots", "noise", "seed"}
    if unknown:
        raise InputError(f"unknown top-level key(s) {sorted(unknown)}")
    noise = doc.get("noise")
    if noise is not None and not isinstance(noise, str):
        raise InputError('must be a model name such as "fastfiz"', field="noise")
    seed = doc.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError("must be a non-negative integer", field="seed")
    table = table_override or doc.get("table", "9ft")
    shots = doc.get("shots")
    if not isinstance(shots, list) or not shots:
        raise InputError("'shots' must be a non-empty list", field="shots")
    n = len(shots)
    balls = np.zeros((n, 10, 2))
    on = np.zeros((n, 10), bool)
    actions = np.zeros((n, 5))
    ids = []
    seen = set()
    for k, s in enumerate(shots):
        if not isinstance(s, dict):
            raise InputError("each shot must be an object", f"#{k}")
        sid = str(s.get("id", f"#{k}"))
        if sid in seen:
            raise InputError("duplicate shot id", sid, "id")
        seen.add(sid)
        ids.append(sid)
        bad = set(s) - set(SHOT_FIELDS)
        if bad:
            raise InputError(f"unknown key(s) {sorted(bad)}", sid)
        bd = s.get("balls")
        if not isinstance(bd, dict):
            raise InputError("must be an object mapping ball ids to [x, y]", sid, "balls")
        for b, xy in bd.items():
            if b not in BALL_IDS:
                raise InputError(f"unknown ball id {b!r} (use cue, 1..9)", sid, f"balls.{b}")
            if not isinstance(xy, (list, tuple)) or len(xy) != 2:
                raise InputError("must be [x, y] in metres", sid, f"balls.{b}")
            i = BALL_IDS.index(b)
            balls[k, i] = [_number(v, sid, f"balls.{b}") for v in xy]
            on[k, i] = True
        if "cue" not in bd:
            raise InputError("the cue ball must be listed", sid, "balls.cue")
        act = s.get("action")
        if not isinstance(act, dict):
            raise InputError("must be an object with V0 and phi", sid, "action")
        bad = set(act) - set(action.FIELDS) - {"cue_ball_id"}
        if bad:
            raise InputError(f"unknown key(s) {sorted(bad)}", sid, "action")
        for j, f in enumerate(action.FIELDS):
            if f not in act:
                if f in action.REQUIRED:
                    raise InputError("is required", sid, f"action.{f}")
                continue
            actions[k, j] = _number(act[f], sid, f"action.{f}")
    return ShotBatch(table, ids, balls, on, actions, shots, noise, seed)


def load_shots(path: str, table_override=None) -> ShotBatch:
    try:
        with open(path) as f:
            doc = json.load(f)
    except FileNotFoundError:
        raise InputError(f"no such file: {path}") from None
    except json.JSONDecodeError as e:
        raise InputError(f"{path} is not valid JSON: {e.msg} at line {e.lineno}") from None
    return parse_shots(doc, table_override)


def shot_summary(res, n: int) -> dict:
    """The JSON summary of shot ``n`` of ``ShotResults`` ``res`` (what ``simulate`` writes)."""
    fh = int(res.first_hit[n])
    return {
        "first_ball_hit": BALL_IDS[fh] if fh >= 0 else None,
        "pocketed": [
            {"ball": BALL_IDS[b], "pocket": POCKET_IDS[p], "t": round(t, 6)}
            for b, p, t in res.pocketed(n)
        ],
        "final": {
            BALL_IDS[b]: [round(float(v), 6) for v in res.final_xy[n, b]]
            for b in range(L.NB)
            if res.on_table[n, b]
        },
        "cushion_hits": {
            BALL_IDS[b]: int(res.cushion_hits[n, b])
            for b in range(L.NB)
            if res.cushion_hits[n, b] > 0
        },
        "rail_after_first_contact": bool(res.any_rail_after_contact[n]),
        "object_balls_to_rail": int(res.object_balls_to_rail[n]),
        "n_events": int(res.n_events[n]),
        "t_total": round(float(res.t_total[n]), 6),
    }


def contexts(batch: ShotBatch) -> list:
    """The ``rules.ShotContext`` of each shot from its optional ``context`` object."""
    out = []
    for sid, shot in zip(batch.ids, batch.raw):
        c = shot.get("context", {}) or {}
        if not isinstance(c, dict):
            raise InputError("must be an object", sid, "context")
        bad = set(c) - {"break", "push_out", "fouls_in_a_row"}
        if bad:
            raise InputError(f"unknown key(s) {sorted(bad)}", sid, "context")
        try:
            out.append(
                rules.ShotContext(
                    is_break=bool(c.get("break", False)),
                    push_out=bool(c.get("push_out", False)),
                    push_out_allowed=bool(c.get("push_out", False)),
                    fouls_in_a_row=int(c.get("fouls_in_a_row", 0)),
                )
            )
        except InputError as e:
            raise InputError(str(e), sid, "context") from None
    return out


def verdicts(batch: ShotBatch, res) -> list:
    """The WPA verdict of each shot (``--rules nine-ball``)."""
    ctxs = contexts(batch)
    if not batch.on_table[:, 1:].any(1).all():
        k = int(np.argmin(batch.on_table[:, 1:].any(1)))
        raise InputError(
            "--rules nine-ball needs an object ball on the table", batch.ids[k], "balls"
        )
    return rules.judge_batch(res, batch.on_table, ctxs)


def result_records(batch: ShotBatch, res, judged=None, trace_step: float | None = None) -> list:
    """One JSON record per shot: its id and summary, then the verdict (``judged``), the
    action played under noise, ``truncated`` and the sampled trace where they apply."""
    out = []
    for k, sid in enumerate(batch.ids):
        r = {"id": sid, **shot_summary(res, k)}
        if judged is not None:
            r["verdict"] = judged[k].to_dict()
        if is_noisy(batch.noise):
            r["action_played"] = {
                f: round(float(v), 6) for f, v in zip(action.FIELDS, res.actions[k])
            }
        if res.truncated[k]:
            r["truncated"] = True
        if trace_step is not None:
            ps = paths(res.trace, k, res.params, step=trace_step)
            r["trace"] = {
                BALL_IDS[b]: [[round(float(x), 5), round(float(y), 5)] for x, y in p]
                for b, p in enumerate(ps)
                if len(p) and batch.on_table[k, b]
            }
        out.append(r)
    return out
