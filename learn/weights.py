"""The weights that ship with the package, and how a training checkpoint becomes them.

A weights file holds only what playing needs: the online network's parameters, its
``NetConfig``, the training config (the player's search, Omega(s) size and sweeps) and a
``provenance`` record (commit, games, tuples, Adam steps, the parameters' SHA-256); the JSON
beside it holds the same record plus the evaluation that measured it. ``ninepool eval/play
--agent rl`` load ``DEFAULT`` when no ``--checkpoint`` is given.

    python -m learn.weights runs/reference/ckpt.pt learn/weights/cpu_fastfiz.pt \\
        --eval runs/reference/compare.json --commit $(git rev-parse --short HEAD)

A weights file can also be derived from another: ``--q-head prior`` zeroes the Q head, so the
file plays with its learned pi and the heuristic Q prior (how the shipped file was made from
the reference run's weights, whose learned Q had died; docs/learning.md).
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import sys
import tempfile
from typing import Optional

import torch

from learn.learner import read_checkpoint
from learn.nets import build_net
from ninepool_ti import ConfigError

WEIGHTS_FORMAT = "ninepool-weights-1"
#: The reference run's weights (configs/reference.yaml; provenance inside the file and in
#: ``weights/cpu_fastfiz.json``).
DEFAULT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "weights", "cpu_fastfiz.pt")


def _digest(state: dict) -> str:
    """SHA-256 of the parameters (names, shapes and bytes, in name order)."""
    h = hashlib.sha256()
    for name in sorted(state):
        t = state[name].detach().cpu().contiguous()
        h.update(name.encode())
        h.update(str(tuple(t.shape)).encode())
        h.update(t.numpy().tobytes())
    return h.hexdigest()


#: What ``export`` may do to the Q head: keep it, or zero it so Q(s, A) is the heuristic prior.
Q_HEADS = ("keep", "prior")


def _source(path: str) -> dict:
    """What a weights file is made from, read from a training checkpoint or another weights
    file: the parameters, their configs, the Adam steps and the run's counters (a weights file
    passes on its own record, and says which file it came from)."""
    payload = read_if_weights(path)
    if payload is not None:
        prov = payload["provenance"]
        return {
            "net": payload["net"],
            "net_config": payload["net_config"],
            "config": payload["config"],
            "adam_steps": int(prov.get("adam_steps", 0)),
            "counters": dict(prov.get("counters", {})),
            "derived_from": {k: prov[k] for k in ("sha256", "commit", "note") if k in prov},
        }
    ck = read_checkpoint(path)
    counters = dict(ck["extra"].get("counters", {}))
    replay = ck["extra"].get("replay") or {}
    if "total_added" in replay:
        counters["tuples"] = int(replay["total_added"])
    return {
        "net": ck["learner"]["net"],
        "net_config": ck["net_config"],
        "config": ck["extra"]["config"],
        "adam_steps": int(ck["learner"]["steps"]),
        "counters": counters,
    }


def _prior_q(state: dict, net_config: dict, path: str) -> dict:
    """``state`` with the Q head zeroed (and the logit form's prior scale at 1), so the net's
    Q(s, A) is exactly the heuristic prior it is a residual around; pi is untouched."""
    if not net_config.get("q_residual"):
        raise ConfigError(
            f"{path}: --q-head prior needs a residual Q (net.q_residual: true); this net's Q "
            "has no prior to fall back to"
        )
    out = {}
    for k, v in state.items():
        if k.startswith("q_head."):
            v = torch.zeros_like(v)
        elif k == "q_prior_scale":
            v = torch.ones_like(v)
        out[k] = v
    return out


def export(
    checkpoint: str,
    out: str,
    provenance: dict,
    q_head: str = "keep",
    untrained_seed: Optional[int] = None,
) -> dict:
    """Write the weights file ``out`` from a training checkpoint (or another weights file);
    returns its provenance (``provenance`` plus the run's counters and the parameters'
    SHA-256). ``q_head="prior"`` zeroes the Q head, so the file plays with the learned pi and
    the heuristic Q prior (docs/learning.md: a learned Q that died). ``untrained_seed``
    replaces the parameters by a fresh initialisation of the same net
    (``torch.manual_seed(untrained_seed)``): the untrained player the trained one is measured
    against, with no games, tuples or Adam steps."""
    if q_head not in Q_HEADS:
        raise ConfigError(f"q_head must be one of {', '.join(Q_HEADS)}, not {q_head!r}")
    src = _source(checkpoint)
    counters, adam_steps = src["counters"], src["adam_steps"]
    if untrained_seed is not None:
        if not 0 <= untrained_seed < 2**63:
            raise ConfigError(f"the untrained seed must be in [0, 2^63), not {untrained_seed}")
        torch.manual_seed(untrained_seed)
        src = dict(src, net=build_net(src["net_config"]).state_dict())
        counters, adam_steps = {k: 0 for k in counters}, 0
    # Contiguous copies: the file does not depend on the layout the net computes in (its
    # convolutions are channels-last).
    state = {k: v.detach().float().contiguous() for k, v in src["net"].items()}
    if q_head == "prior":
        state = _prior_q(state, src["net_config"], checkpoint)
    prov = {
        **provenance,
        "checkpoint": os.path.basename(checkpoint),
        "adam_steps": adam_steps,
        "counters": counters,
        "sha256": _digest(state),
    }
    if untrained_seed is not None:
        prov["untrained_seed"] = untrained_seed
    if "derived_from" in src:
        prov["derived_from"] = src["derived_from"]
    if q_head != "keep":
        prov["q_head"] = q_head
    # The evaluation goes in the JSON beside the file only, so recording a new one (export
    # again with --eval) leaves the weights file byte for byte the same.
    payload = {
        "format": WEIGHTS_FORMAT,
        "net": state,
        "net_config": src["net_config"],
        "config": src["config"],
        "provenance": {k: v for k, v in prov.items() if k != "evaluation"},
    }
    buf = io.BytesIO()
    torch.save(payload, buf)
    folder = os.path.dirname(os.path.abspath(out))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".weights-", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(buf.getvalue())
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return prov


def read(path: str, device: str = "cpu") -> dict:
    """The payload of a weights file, its parameters checked against the stored SHA-256."""
    if not os.path.exists(path):
        raise ConfigError(f"no such weights file: {path}")
    try:
        payload = torch.load(path, map_location=device, weights_only=True)
    except Exception as e:  # a truncated or foreign file
        raise ConfigError(f"cannot read weights {path}: {e}") from None
    payload = _checked(payload, path)
    if payload is None:
        raise ConfigError(f"{path} is not a {WEIGHTS_FORMAT} file")
    return payload


def read_if_weights(path: str, device: str = "cpu"):
    """``read(path)`` if ``path`` is a weights file, else None (a training checkpoint, say),
    loading the file once."""
    try:
        payload = torch.load(path, map_location=device, weights_only=True)
    except Exception:
        return None
    return _checked(payload, path)


def _checked(payload, path: str):
    """``payload`` if it is a weights file's (None if it is not one); a weights file whose
    parameters do not match their SHA-256 is a ConfigError."""
    if not isinstance(payload, dict) or payload.get("format") != WEIGHTS_FORMAT:
        return None
    if _digest(payload["net"]) != payload["provenance"].get("sha256"):
        raise ConfigError(f"{path} is damaged: its parameters do not match their SHA-256")
    return payload


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m learn.weights",
        description="write a weights file (what `--agent rl` loads) from a training checkpoint",
    )
    ap.add_argument("checkpoint", help="runs/NAME/ckpt.pt, or a weights file to derive from")
    ap.add_argument("out", help="the weights file to write (.pt)")
    ap.add_argument("--eval", help="a benchmarks/compare_agents.py JSON to record")
    ap.add_argument(
        "--commit", default="", help="the commit the run was trained (or the file derived) at"
    )
    ap.add_argument("--note", default="", help="a free-text line for the provenance")
    ap.add_argument(
        "--q-head",
        choices=Q_HEADS,
        default="keep",
        help="prior: zero the Q head, so the file plays with its learned pi and the heuristic "
        "Q prior (needs a residual Q; the SHA-256 and provenance record it)",
    )
    ap.add_argument(
        "--untrained",
        type=int,
        metavar="SEED",
        help="write the same net freshly initialised (torch seed SEED) instead of its trained "
        "parameters: the untrained baseline (counters and Adam steps 0)",
    )
    args = ap.parse_args(argv)
    try:
        prov = {"commit": args.commit, "note": args.note}
        if args.eval:
            with open(args.eval) as f:
                ev = json.load(f)
            prov["evaluation"] = ev  # per-game outcomes included: compare_agents --merge reads it
        prov = export(
            args.checkpoint, args.out, prov, q_head=args.q_head, untrained_seed=args.untrained
        )
    except (ConfigError, OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    side = os.path.splitext(args.out)[0] + ".json"
    with open(side, "w") as f:
        json.dump(prov, f, indent=1)
    print(f"wrote {args.out} ({os.path.getsize(args.out) / 1e6:.1f} MB) and {side}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
