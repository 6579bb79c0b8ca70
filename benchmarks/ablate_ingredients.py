"""What each training ingredient adds, on the same games (issue 16; docs/learning.md).

Self-play mixes several sources of training tuples, and measuring whole training runs against
each other mixes their games too. Here every recipe learns from **one corpus of games**, from
**the same initial weights**, for **the same number of Adam steps**; then each recipe's net
plays the same evaluation games (``compare_agents.py``), so the only difference between two
rows is which of the corpus's tuples the net was trained on, and how they were valued.

    python benchmarks/ablate_ingredients.py collect --games 3000 --out corpus.npz
    python benchmarks/ablate_ingredients.py train corpus.npz --recipe replay --out replay.pt
    python benchmarks/compare_agents.py --agents rl:checkpoint=replay.pt \\
        rl:checkpoint=untrained.pt --games 1000 --seed 2031 --side-by-side 16

``collect`` plays the games with ``--player`` (default: the shipped net's config freshly
initialised, searching as ``rl`` does in evaluation: mcts's budget, the run-out value) and
keeps every tuple self-play can make, each tagged by its source (``learn.selfplay.SOURCES``):
the shot played; the first 8 noisy replays of each tried root macro's best candidate, whose
micro is that candidate's (so the pi loss on them is expert iteration: pi toward the
search's best micro for every tried macro, not only the one played); and the search's value
of each such candidate (a terminal tuple whose reward is that value). ``train`` starts from
``--init`` (the same untrained file by default) and samples only the recipe's sources:

- ``played``: the shot played only (the paper's tuples);
- ``replay``: the played shots and the noisy replays;
- ``value``: those and the search's values;

each with the learner's ``--bootstrap`` (default ``value``: 2 V(s') - 1 of the shipped run-out
value, a target that cannot drift through the net; ``net`` is the paper's max Q(s')).
The corpus and every weights file are written atomically; the weights file's provenance
names the corpus's SHA-256, the recipe, the bootstrap and the steps.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import io
import json
import os
import sys
import tempfile

import numpy as np

RECIPES = {
    "played": ("played",),
    "replay": ("played", "replay"),
    "value": ("played", "replay", "value"),
}


def _fail(msg: str) -> None:
    print(f"ablate_ingredients: error: {msg}", file=sys.stderr)
    raise SystemExit(2)


def _need(*paths) -> None:
    """A one-line error for the first given path that does not exist."""
    for p in filter(None, paths):
        if not os.path.exists(p):
            _fail(f"no such file: {p}")


def _sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def untrained(out: str, seed: int = 0) -> str:
    """The shipped net's config freshly initialised (``python -m learn.weights ...
    --untrained SEED``), written to ``out``."""
    from learn import weights

    weights.export(weights.DEFAULT, out, {}, untrained_seed=seed)  # atomic
    return out


def collect(
    games: int,
    seed: int,
    out: str,
    player: str | None = None,
    noise: str = "fastfiz",
    side_by_side: int = 16,
    chunk: int = 64,
    replay_tuples: int = 8,
    progress: bool = True,
) -> dict:
    """Play ``games`` games (ids 0..games-1 of ``seed``) with the rl player of ``player`` (a
    weights file or checkpoint; None: an untrained net, seed 0) and write every tuple of
    every source to ``out`` (.npz: the replay's fields, ``source`` as an index into
    ``learn.selfplay.SOURCES``, and a ``meta`` JSON record). Returns the record."""
    import torch

    from learn.agent import RLAgent
    from learn.learner import atomic_write
    from learn.replay_buffer import stack_transitions
    from learn.selfplay import SOURCES, play_games
    from ninepool_ti.physics import runtime

    runtime.init()
    with tempfile.TemporaryDirectory() as tmpdir:
        path = player or untrained(os.path.join(tmpdir, "untrained.pt"))
        agent = RLAgent(checkpoint=path, noise=noise)
    parts, run_outs, shots = [], 0, 0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=games, desc="collect", unit="game", file=sys.stderr)
    for start in range(0, games, chunk):
        ids = range(start, min(games, start + chunk))
        with torch.no_grad():
            logs = play_games(agent, ids, seed, noise, side_by_side, 40, 0.0, replay_tuples, True)
        for lg in logs:
            arrays = stack_transitions(lg.transitions)
            arrays["source"] = np.array([SOURCES.index(s) for s in lg.sources], np.int8)
            parts.append(arrays)
            run_outs += int(lg.run_out)
            shots += len(lg.shots)
        if bar is not None:
            bar.update(len(logs))
            bar.set_postfix(run_out=f"{run_outs / (start + len(logs)):.1%}")
    if bar is not None:
        bar.close()
    data = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    counts = {s: int((data["source"] == i).sum()) for i, s in enumerate(SOURCES)}
    meta = dict(
        player=player or "untrained (shipped config, seed 0)",
        games=games,
        seed=seed,
        noise=noise,
        run_outs=run_outs,
        shots=shots,
        tuples=counts,
        replay_tuples=replay_tuples,
    )
    data["meta"] = np.array(json.dumps(meta))

    buf = io.BytesIO()
    np.savez(buf, **data)
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    atomic_write(out, buf.getvalue())
    return meta


def load_corpus(path: str) -> tuple:
    """(arrays, meta) of a ``collect`` file; a one-line error for anything else."""
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        meta = json.loads(str(data.pop("meta")))
        missing = sorted({"source", "games", "run_outs"} - set(data) - set(meta))
    except (OSError, ValueError, KeyError) as e:
        _fail(f"{path} is not a corpus written by 'collect': {e}")
    from learn.replay_buffer import FIELDS

    missing += [k for k in FIELDS if k != "tuple_id" and k not in data]
    if missing:
        _fail(f"{path} is not a corpus written by 'collect': it lacks {', '.join(missing)}")
    return data, meta


def recipe_rows(source: np.ndarray, recipe: str) -> np.ndarray:
    """The corpus rows a recipe trains on."""
    from learn.selfplay import SOURCES

    keep = [SOURCES.index(s) for s in RECIPES[recipe]]
    return np.flatnonzero(np.isin(source, keep))


def train(
    corpus: str,
    recipe: str,
    out: str,
    steps: int = 4000,
    bootstrap: str = "value",
    init: str | None = None,
    seed: int = 0,
    progress: bool = True,
) -> dict:
    """Train the net of ``init`` (None: untrained, seed 0) for ``steps`` Adam steps on
    ``recipe``'s rows of ``corpus``, with its own config's learner settings and
    ``bootstrap``; write the weights file ``out``. Returns its provenance."""
    from learn import weights
    from learn.agent import load_player
    from learn.learner import Learner
    from learn.replay_buffer import FIELDS, ReplayBuffer

    data, meta = load_corpus(corpus)
    rows = recipe_rows(data["source"], recipe)
    if len(rows) == 0:
        _fail(f"{corpus} holds no tuples of recipe {recipe!r}")
    with tempfile.TemporaryDirectory() as tmpdir:
        path = init or untrained(os.path.join(tmpdir, "untrained.pt"))
        net, cfg = load_player(path)
        lcfg = dataclasses.replace(cfg.learner, bootstrap=bootstrap)
        learner = Learner(net.train(), lcfg)
        buf = ReplayBuffer(capacity=len(rows))
        buf.add_batch({k: data[k][rows] for k in FIELDS if k != "tuple_id"})
        rng = np.random.default_rng(seed)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=steps, desc=f"train {recipe}", unit="step", file=sys.stderr)
        losses = []
        for i in range(steps):
            losses.append(learner.step(buf.sample(lcfg.batch, rng)))
            if bar is not None:
                bar.update(1)
                if i % 50 == 0:
                    bar.set_postfix(
                        q=f"{losses[-1]['loss_q']:.3f}", pi=f"{losses[-1]['loss_pi']:.3f}"
                    )
        if bar is not None:
            bar.close()
        ckpt = os.path.join(tmpdir, "ckpt.pt")
        counters = dict(games=meta["games"], tuples=len(rows), run_outs=meta["run_outs"])
        cfg = dataclasses.replace(cfg, learner=lcfg)
        learner.save_checkpoint(ckpt, dict(config=cfg.to_dict(), counters=counters))
        first = {k: float(np.mean([x[k] for x in losses[:100]])) for k in losses[0]}
        last = {k: float(np.mean([x[k] for x in losses[-100:]])) for k in losses[0]}
        prov = dict(
            note=f"benchmarks/ablate_ingredients.py: recipe {recipe!r}, offline on one corpus",
            recipe=recipe,
            sources=list(RECIPES[recipe]),
            bootstrap=bootstrap,
            steps=steps,
            corpus=dict(sha256=_sha256(corpus), **meta),
            losses_first_100=first,
            losses_last_100=last,
        )
        return weights.export(ckpt, out, prov)


def main(argv=None) -> int:
    from learn.learner import BOOTSTRAPS
    from ninepool_ti import ConfigError

    ap = argparse.ArgumentParser(
        prog="ablate_ingredients.py",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("collect", help="play the corpus's games, every tuple tagged")
    c.add_argument("--games", type=int, default=3000, help="games (3000)")
    c.add_argument("--seed", type=int, default=6001, help="their seed (6001)")
    c.add_argument("--player", help="a weights file or checkpoint (an untrained net)")
    c.add_argument("--noise", default="fastfiz", help="execution noise (fastfiz)")
    c.add_argument("--side-by-side", type=int, default=16, help="games at a time (16)")
    c.add_argument("--out", required=True, help="the corpus to write (.npz)")
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    t = sub.add_parser("train", help="train one recipe offline on a corpus")
    t.add_argument("corpus", help="a file written by collect")
    t.add_argument("--recipe", choices=sorted(RECIPES), required=True)
    t.add_argument("--steps", type=int, default=4000, help="Adam steps (4000)")
    t.add_argument("--bootstrap", choices=BOOTSTRAPS, default="value")
    t.add_argument("--init", help="initial weights (the untrained net, seed 0)")
    t.add_argument("--seed", type=int, default=0, help="the sampling seed (0)")
    t.add_argument("--out", required=True, help="the weights file to write (.pt)")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    want = ".npz" if args.cmd == "collect" else ".pt"
    if not args.out.endswith(want):
        _fail(f"--out must end in {want}, not {args.out!r}")
    if not 0 <= args.seed < 2**64:
        _fail(f"--seed must be in [0, 2^64), not {args.seed}")
    try:
        if args.cmd == "collect":
            if args.games < 1 or args.side_by_side < 1:
                _fail("--games and --side-by-side must be >= 1")
            _need(args.player)
            meta = collect(
                args.games,
                args.seed,
                args.out,
                args.player,
                args.noise,
                args.side_by_side,
                progress=not args.quiet,
            )
            print(json.dumps(meta))
        else:
            if args.steps < 1:
                _fail("--steps must be >= 1")
            _need(args.corpus, args.init)
            prov = train(
                args.corpus,
                args.recipe,
                args.out,
                args.steps,
                args.bootstrap,
                args.init,
                args.seed,
                progress=not args.quiet,
            )
            print(json.dumps({k: prov[k] for k in ("recipe", "bootstrap", "steps", "sha256")}))
    except ConfigError as e:
        _fail(str(e))
    except OSError as e:
        _fail(f"cannot write {args.out}: {e.strerror or e}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
