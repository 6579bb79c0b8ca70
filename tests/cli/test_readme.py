"""README.md is true: every fenced block is run or checked, and what it shows is what the
program prints and writes.

A block's kind is its language or the HTML comment on the line before it:

- ```python: run in order, in one namespace; a following ``<!-- test: printed -->`` block
  is what it prints;
- ```console: each ``$ ninepool ...`` line runs (``cli.main``, in one folder for the whole
  README) and the lines after it are what it prints; ``<!-- test: slow -->`` marks the slow
  ones (run by the slow test);
- ``<!-- test: file NAME -->``: written to NAME before the commands after it run;
- ``<!-- test: output NAME -->``: NAME as the commands before it wrote it (JSON compared as
  data, so the README may wrap it);
- ``<!-- test: synopsis -->``: each ``ninepool`` line parses with every choice it shows;
  ``pip`` and ``ray`` lines are set-up for other machines and not run;
- ``<!-- test: make -->``: each ``make X`` names a target of the Makefile.

Timings are not compared: the number before ``ms/decision`` and JSON fields ending in ``_s``.

``python tests/cli/test_readme.py`` (with the package installed or on PYTHONPATH) runs
everything and writes what the program gives into README.md: that is how its outputs are made.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import shlex
import tempfile
from dataclasses import dataclass
from pathlib import Path

import pytest

import ninepool_ti
from ninepool_ti.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
FENCE = re.compile(
    r"(?:<!-- test: (?P<marker>[^>]*?) -->\n)?```(?P<lang>\w*)\n(?P<body>.*?)```", re.S
)
NOT_RUN = ("pip", "ray")  # synopsis lines for cluster set-up, not runnable in a test


@dataclass
class Block:
    kind: str  # python, printed, console, file, output, synopsis, make, or "" (unknown)
    name: str  # the file of file/output blocks
    slow: bool
    body: str
    span: tuple  # (start, end) of the body in the README text
    line: int  # README line of the opening fence


def blocks(text: str) -> list:
    out = []
    for m in FENCE.finditer(text):
        words = [w.strip() for w in (m["marker"] or "").replace(",", " ").split()]
        slow = "slow" in words
        words = [w for w in words if w != "slow"]
        kind = words[0] if words else {"python": "python", "console": "console"}.get(m["lang"], "")
        name = words[1] if len(words) > 1 else ""
        line = text.count("\n", 0, m.start("body"))
        out.append(Block(kind, name, slow, m["body"], m.span("body"), line))
    return out


BLOCKS = blocks(README.read_text())


def masked_lines(text: str) -> list:
    return [re.sub(r"\d+ ms/decision", "N ms/decision", ln) for ln in text.strip().splitlines()]


def without_timings(obj):
    if isinstance(obj, dict):
        return {k: without_timings(v) for k, v in obj.items() if not k.endswith("_s")}
    if isinstance(obj, list):
        return [without_timings(v) for v in obj]
    return obj


def console_steps(body: str) -> list:
    """[(argv after 'ninepool', shown output)] of a console block."""
    steps = []
    for line in body.splitlines():
        if line.startswith("$ "):
            argv = shlex.split(line[2:])
            assert argv[0] == "ninepool", f"README console runs only ninepool: {line}"
            steps.append((argv[1:], []))
        else:
            assert steps, f"output before any command: {line}"
            steps[-1][1].append(line)
    return [(argv, "\n".join(shown)) for argv, shown in steps]


def run_ninepool(argv: list) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv)
    assert code == 0, f"ninepool {' '.join(argv)} exited {code}"
    return out.getvalue()


def session(folder: Path, want) -> list:
    """Run the blocks ``want(block)`` selects in README order inside ``folder``; return
    [(block, what the program gives for it)] for the blocks that show an output."""
    got, ns, printed = [], {}, ""
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        for b in BLOCKS:
            if not want(b):
                continue
            if b.kind == "python":
                out = io.StringIO()
                with contextlib.redirect_stdout(out):
                    exec(compile(b.body, str(README), "exec"), ns)
                printed = out.getvalue()
            elif b.kind == "printed":
                got.append((b, printed))
            elif b.kind == "file":
                (folder / b.name).write_text(b.body)
            elif b.kind == "console":
                lines = []
                for argv, _ in console_steps(b.body):
                    lines.append("$ " + shlex.join(["ninepool", *argv]))
                    lines += run_ninepool(argv).rstrip("\n").splitlines()
                got.append((b, "\n".join(lines) + "\n"))
            elif b.kind == "output":
                got.append((b, (folder / b.name).read_text()))
    finally:
        os.chdir(cwd)
    return got


def check(got: list) -> None:
    assert got, "nothing was compared"
    for b, actual in got:
        where = f"README.md line {b.line}: {b.kind} {b.name}"
        if b.kind == "output":
            shown, real = json.loads(b.body), json.loads(actual)
            assert without_timings(shown) == without_timings(real), where
        else:
            assert masked_lines(b.body) == masked_lines(actual), where


# ----- the tests ---------------------------------------------------------------------------
def test_every_block_is_run_or_checked():
    kinds = [b.kind for b in BLOCKS]
    assert "" not in kinds, f"a README block the test does not know: {BLOCKS[kinds.index('')]}"
    for k in ("python", "printed", "console", "file", "output", "synopsis", "make"):
        assert k in kinds, k
    for prev, b in zip(BLOCKS, BLOCKS[1:]):
        if b.kind == "printed":
            assert prev.kind == "python", "a printed block follows its python snippet"


def test_the_examples_print_and_write_what_the_readme_shows(tmp_path):
    check(session(tmp_path, lambda b: not b.slow))


@pytest.mark.slow
def test_the_slow_examples_print_and_write_what_the_readme_shows(tmp_path):
    check(session(tmp_path, lambda b: b.slow or b.kind == "file"))


def _variants(tokens: list) -> list:
    """The token lists of a synopsis line: each ``a|b|c`` token in turn takes each of its
    choices while the others take their first."""
    firsts = [t.split("|")[0] for t in tokens]
    out = [firsts]
    for i, t in enumerate(tokens):
        for alt in t.split("|")[1:]:
            out.append(firsts[:i] + [alt] + firsts[i + 1 :])
    return out


def synopsis_lines() -> list:
    lines = []
    for b in BLOCKS:
        if b.kind != "synopsis":
            continue
        for raw in b.body.splitlines():
            text = raw.split("#")[0].rstrip().rstrip("\\").strip()
            if not text:
                continue
            if raw.startswith((" ", "\t")) and lines:  # a continuation line
                lines[-1] += " " + text
            else:
                lines.append(text)
    return lines


def test_the_synopsis_shows_options_the_parser_takes():
    lines = synopsis_lines()
    assert sum(ln.startswith("ninepool ") for ln in lines) >= 8
    for line in lines:
        words = shlex.split(line.replace("[", " ").replace("]", " "))
        if words[0] in NOT_RUN:
            continue
        assert words[0] == "ninepool", line
        for argv in _variants(words[1:]):
            with contextlib.redirect_stdout(io.StringIO()):
                try:
                    build_parser().parse_args(argv)
                except SystemExit as e:  # --help exits 0; a rejected option exits 2
                    assert e.code == 0, f"ninepool {' '.join(argv)} does not parse"


def test_every_make_target_the_readme_names_exists():
    text = README.read_text()
    targets = set(re.findall(r"^([\w-]+):", (ROOT / "Makefile").read_text(), re.M))
    named = set(re.findall(r"`make ([\w-]+)`", text))
    for b in BLOCKS:
        if b.kind == "make":
            named |= set(re.findall(r"^make ([\w-]+)", b.body, re.M))
    assert {"demo", "test", "bench", "lint", "test-fast", "venv"} <= named
    assert named <= targets, named - targets


def test_the_inline_api_calls_construct():
    calls = re.findall(
        r"`(?:\w+=)?((?:PhysicsParams|make_table|get_noise)\([^`]*\))`", README.read_text()
    )
    assert len(calls) >= 2
    ns = {name: getattr(ninepool_ti, name) for name in ninepool_ti.__all__}
    for call in calls:
        assert eval(call, ns) is not None, call


# ----- regeneration ------------------------------------------------------------------------
def pretty(obj, indent: int = 0, width: int = 96) -> str:
    """JSON that fits ``width``: a value on one line where it fits, else its members on lines
    of their own, packed while they fit."""
    flat = json.dumps(obj)
    if indent + len(flat) <= width or not isinstance(obj, (dict, list)) or not obj:
        return flat
    if isinstance(obj, dict):
        members = [
            f"{json.dumps(k)}: " + pretty(v, indent + len(json.dumps(k)) + 3, width)
            for k, v in obj.items()
        ]
        opening, closing = "{", "}"
    else:
        members = [pretty(v, indent + 1, width) for v in obj]
        opening, closing = "[", "]"
    lines, cur = [], ""
    for m in members:
        if cur and ("\n" in m or "\n" in cur or indent + 1 + len(cur) + 2 + len(m) > width):
            lines.append(cur)
            cur = m
        else:
            cur = f"{cur}, {m}" if cur else m
    lines.append(cur)
    return opening + (",\n" + " " * (indent + 1)).join(lines) + closing


def regenerate() -> None:
    """Run every block and write what the program gives into README.md."""
    text = README.read_text()
    with tempfile.TemporaryDirectory() as d:
        got = session(Path(d), lambda b: True)
    for b, actual in sorted(got, key=lambda g: -g[0].span[0]):  # from the end: spans hold
        body = pretty(json.loads(actual)) + "\n" if b.kind == "output" else actual
        text = text[: b.span[0]] + body + text[b.span[1] :]
    README.write_text(text)
    print(f"wrote {README} ({len(got)} outputs)")


if __name__ == "__main__":
    regenerate()
