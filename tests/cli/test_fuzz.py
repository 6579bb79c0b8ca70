"""Mutated shot and state files through the command line: every one either works (exit 0,
the output written) or gets one line on stderr with exit 2 and leaves the output folder empty;
never a traceback, a numpy warning or a temporary file.

The mutations are seeded (the same files every run): wrong types, huge, tiny and non-finite
numbers, deep nesting, missing and extra keys, repeated keys, truncation, flipped bytes and
other encodings, one to three at a time, on a valid file.
"""

import copy
import json
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from ninepool_ti.cli import main

SHOTS = {
    "table": "9ft",
    "noise": "fastfiz",
    "seed": 5,
    "shots": [
        {
            "id": "s1",
            "balls": {"cue": [0.8142, 0.9280], "1": [0.9583, 1.4662], "9": [0.3, 2.1]},
            "action": {"V0": 1.5, "phi": 75.0, "theta": 5.0, "a": 0.1, "b": -0.2},
            "context": {"break": False, "push_out": False, "fouls_in_a_row": 1},
        },
        {"id": "s2", "balls": {"cue": [0.6, 0.5], "2": [0.6, 1.2]}, "action": {"V0": 1, "phi": 90}},
    ],
}
STATE = {"table": "9ft", "balls": {"cue": [0.6, 0.5], "1": [0.6, 1.5], "2": [0.3, 2.0]}}

# Placeholders a mutation puts in the document, replaced in its text (json cannot write them).
TOKENS = {
    '"@HUGE_INT@"': "1" + "0" * 400,
    '"@LONG_INT@"': "7" * 5000,
    '"@BIG_FLOAT@"': "1e400",
    '"@DEEP@"': "[" * 100_000 + "]" * 100_000,
    '"@DEEP_OBJ@"': '{"a":' * 5000 + "1" + "}" * 5000,
}
ODD_VALUES = [
    None,
    True,
    False,
    "abc",
    "",
    "no",
    "fastfiz*nan",
    [],
    {},
    [1],
    [1, 2, 3],
    {"a": 1},
    0,
    -1,
    2.5,
    2**64,
    -(2**63),
    1e308,
    -1e308,
    5e-324,
    -0.0,
    float("nan"),
    float("inf"),
    float("-inf"),
    "@HUGE_INT@",
    "@LONG_INT@",
    "@BIG_FLOAT@",
    "@DEEP@",
    "@DEEP_OBJ@",
    [[[[[[[[[[1]]]]]]]]]],
    "\ud800",
    "é\n\t\"'",
    "x" * 10_000,
]


def _slots(node, path=()):
    """Every (container, key) in the document, depth first."""
    out = []
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for k, v in items:
        out.append((node, k))
        if isinstance(v, (dict, list)):
            out.extend(_slots(v, path + (k,)))
    return out


def _mutate_doc(doc, rng):
    slots = _slots(doc)
    kind = rng.choice(["value", "value", "value", "delete", "extra", "swap"])
    if kind == "value" or not slots:
        node, k = rng.choice(slots) if slots else (doc, "shots")
        node[k] = copy.deepcopy(rng.choice(ODD_VALUES))
    elif kind == "delete":
        node, k = rng.choice(slots)
        del node[k]
    elif kind == "extra":
        dicts = [n for n, _ in slots if isinstance(n, dict)] or [doc]
        rng.choice(dicts)[rng.choice(["extra", "id", "V0", "cue", "context", "10"])] = 1
    else:  # a shot or ball copied over another: duplicate ids, overlapping balls
        node, k = rng.choice(slots)
        other_node, other_k = rng.choice(slots)
        node[k] = copy.deepcopy(other_node[other_k])
    return doc


def _text(doc) -> str:
    text = json.dumps(doc)
    for token, raw in TOKENS.items():
        text = text.replace(token, raw)
    return text


def _mutate_bytes(data: bytes, rng) -> bytes:
    kind = rng.choice(["truncate", "flip", "utf16", "utf32", "latin1", "bom", "dupkey", "nul"])
    if kind == "truncate":
        return data[: rng.randrange(len(data))]
    if kind == "flip":
        b = bytearray(data)
        for _ in range(rng.randint(1, 4)):
            b[rng.randrange(len(b))] = rng.randrange(256)
        return bytes(b)
    text = data.decode("utf-8", "surrogatepass")
    if kind == "utf16":
        return text.encode("utf-16", "surrogatepass")
    if kind == "utf32":
        return text.encode("utf-32", "surrogatepass")
    if kind == "latin1":
        return text.replace('"s1"', '"s\u00e9"').encode("latin-1", "replace")
    if kind == "bom":  # a UTF-8 byte-order mark: allowed
        return b"\xef\xbb\xbf" + data
    if kind == "dupkey":
        return data.replace(b'"V0": 1.5', b'"V0": 1.5, "V0": 2.0', 1)
    return data[:10] + b"\x00" + data[10:]


def mutated_files(n: int, seed: int):
    """n (command, file bytes) pairs, seeded."""
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        command = rng.choices(["simulate", "render", "features"], [8, 1, 1])[0]
        doc = copy.deepcopy(STATE if command == "features" else SHOTS)
        for _ in range(rng.choice([1, 1, 2, 3])):
            doc = _mutate_doc(doc, rng)
        data = _text(doc).encode("utf-8", "surrogatepass")
        if rng.random() < 0.25:
            data = _mutate_bytes(data, rng)
        extra = []
        if command == "simulate":
            extra = rng.choice([[], ["--trace"], ["--rules", "nine-ball"], ["--table", "7ft"]])
        out.append((command, data, extra))
    return out


def argv(command, src, out_dir, extra):
    if command == "simulate":
        return ["simulate", "--input", src, "--output", os.path.join(out_dir, "r.json"), *extra]
    if command == "render":
        return [
            "render",
            "--input",
            src,
            "--shot",
            "s1",
            "--output",
            os.path.join(out_dir, "r.png"),
        ]
    return ["features", "--state", src, "--output", os.path.join(out_dir, "f.png")]


def check(code, err, out_dir):
    left = sorted(os.listdir(out_dir))
    assert "Traceback" not in err and "Warning" not in err, err[-2000:]
    if code == 0:
        assert len(left) == 1 and not left[0].startswith("."), left
        return "ok"
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, (code, err[-2000:])
    assert lines[0].startswith("ninepool ") and ": error: " in lines[0]
    assert left == [], left
    return "refused"


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_three_hundred_mutated_files_in_process(tmp_path, capsys):
    outcomes = {"ok": 0, "refused": 0}
    for i, (command, data, extra) in enumerate(mutated_files(300, seed=14)):
        src = tmp_path / f"in{i}.json"
        src.write_bytes(data)
        out_dir = tmp_path / f"out{i}"
        out_dir.mkdir()
        code = main(argv(command, str(src), str(out_dir), extra))
        err = capsys.readouterr().err
        outcomes[check(code, err, out_dir)] += 1
        if code == 0 and command == "simulate":
            results = json.loads((out_dir / "r.json").read_text())["results"]
            assert len(results) == len(json.loads(data.decode("utf-8-sig"))["shots"])
    # The mix exercises both sides: some mutations leave a valid file.
    assert outcomes["ok"] >= 10 and outcomes["refused"] >= 200, outcomes


@pytest.mark.slow  # 4 interpreters each importing torch and Taichi: 15-140 s on this machine
def test_a_handful_through_a_real_process(tmp_path):
    """Real exit codes and stderr (where warnings and tracebacks print): three mutated files
    and the valid one, run side by side."""
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root)}
    files = mutated_files(3, seed=2) + [("simulate", _text(SHOTS).encode(), ["--trace"])]
    runs = []
    for i, (command, data, extra) in enumerate(files):
        src = tmp_path / f"in{i}.json"
        src.write_bytes(data)
        out_dir = tmp_path / f"out{i}"
        out_dir.mkdir()
        cmd = [sys.executable, "-m", "ninepool_ti", *argv(command, str(src), str(out_dir), extra)]
        p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        runs.append((p, out_dir))
    outcomes = []
    for p, out_dir in runs:
        _, err = p.communicate(timeout=300)
        outcomes.append(check(p.returncode, err.decode(errors="replace"), out_dir))
    assert outcomes[-1] == "ok" and "refused" in outcomes[:-1]
