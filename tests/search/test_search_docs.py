"""The plug-in example of docs/search.md runs as written."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from search.examples.__main__ import main

DOC = Path(__file__).resolve().parents[2] / "docs" / "search.md"


def test_the_docs_example_runs_and_finds_the_better_target():
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert blocks, "docs/search.md has no python example"
    namespace = {}
    exec(compile(blocks[0], str(DOC), "exec"), namespace)
    decision = namespace["decision"]
    # Both targets are reachable; the search finds a power close to either goal.
    goal = 0.5 if decision.macro == "near" else 1.5
    assert abs(decision.micro[0] - goal) < 0.05
    assert decision.value > 0.95 and decision.num_trials > 200
    assert isinstance(decision.micro, np.ndarray)


@pytest.mark.slow
def test_the_putting_benchmark_prints_what_the_docs_show(capsys):
    """docs/search.md shows the output of ``python -m search.examples --json``."""
    text = DOC.read_text()
    cmd = text.index("`python -m search.examples --json`")
    shown = re.search(r"```json\n(.*?)```", text[cmd:], flags=re.S)[1]
    assert main(["--json"]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads(shown)


def _table_names(text: str, heading: str) -> set:
    """The backquoted names in the first column of the table under ``heading``."""
    table = re.search(r"((?:^\|.*\n)+)", text[text.index(heading) :], flags=re.M)[1]
    rows = re.findall(r"^\| ([^|]+) \|", table, flags=re.M)
    return {name for row in rows for name in re.findall(r"`(\w+)`", row)}


def test_the_docs_tables_name_every_config_and_decision_field():
    import dataclasses

    from search import Decision, SearchConfig

    text = DOC.read_text()
    config = {f.name for f in dataclasses.fields(SearchConfig)}
    assert config - _table_names(text, "## `SearchConfig`") == set()
    decision = {f.name for f in dataclasses.fields(Decision)} - {"state"}
    assert decision - _table_names(text, "### What `plan` returns") == set()
