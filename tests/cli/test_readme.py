"""The README's Python snippets run as written (in order, in one namespace)."""

import re
from pathlib import Path

README = (Path(__file__).resolve().parents[2] / "README.md").read_text()
SNIPPETS = re.findall(r"```python\n(.*?)```", README, re.S)


def test_the_readme_has_python_snippets():
    assert len(SNIPPETS) >= 3


def test_every_python_snippet_runs(capsys):
    ns = {}
    for code in SNIPPETS:
        exec(compile(code, "README.md", "exec"), ns)
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "1"  # the example shot hits the 1 first
    assert ns["d"].macro in list(ns["game"].macros(ns["root"]))
    assert len(ns["choice"].action) == 5
