"""Outcome agreement and cue-ball final distance to pooltool 0.6.0 on the played shots
(tests/data/pooltool_played_shots.json), per macro kind, for each cushion geometry and model.

    python benchmarks/played_shots.py [--geometry pooltool exact] [--cushion stronge_compliant]
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

from ninepool_ti import simulate_shots
from ninepool_ti.physics.params import CUSHION_GEOMETRIES, CUSHION_MODELS, DEFAULT

ROOT = Path(__file__).resolve().parent.parent


def _played():
    # The test module owns the data loading and the comparison; reuse it as is.
    spec = importlib.util.spec_from_file_location(
        "played", ROOT / "tests" / "physics" / "test_played_shots.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--geometry", nargs="+", default=list(CUSHION_GEOMETRIES))
    ap.add_argument("--cushion", nargs="+", default=list(CUSHION_MODELS))
    args = ap.parse_args(argv)
    played = _played()
    arrays = played.arrays()
    for g in args.geometry:
        for c in args.cushion:
            res = simulate_shots(*arrays, params=DEFAULT.replace(cushion_geometry=g, cushion=c))
            print(f"\ncushion_geometry={g} cushion={c} truncated={int(res.truncated.sum())}")
            played.print_report(played.report(res))


if __name__ == "__main__":
    main()
