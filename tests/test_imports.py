"""The import rules of the design card, read from the source (AST), not from a running process.

- ``ninepool_ti``: physics imports nothing of game, agents or io; game imports physics and
  the search library; agents import game, physics and search; only the CLI and the Gymnasium
  environments (``envs``, which nothing imports) import io; nothing imports ``learn`` (it adds
  its command and agent through entry points).
- ``learn`` uses the public names of ``ninepool_ti`` and ``search`` (nothing private, no kernels).
- ``search`` imports numpy and the standard library only.
- No import circles among the project's modules; imports sit at the top of the file, except an
  optional heavy third-party dependency, marked with a comment on its line.
"""

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("ninepool_ti", "learn", "search")
HEAVY = {"torch", "ray", "matplotlib", "PIL", "tqdm", "cv2", "filterpy", "av", "gymnasium"}
# What each room of ninepool_ti may import from the project (besides itself and errors).
ALLOWED = {
    "physics": {"physics"},
    "game": {"physics", "game", "search"},
    "agents": {"physics", "game", "agents", "search"},
    "io": {"physics", "game", "io"},
    "envs": {"physics", "game", "agents", "io", "envs"},
    "cli": {"physics", "game", "agents", "io", "root"},
    "root": {"physics", "game", "agents", "root"},
}


def _modules():
    out = {}
    for pkg in PACKAGES:
        for f in (ROOT / pkg).rglob("*.py"):
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


MODULES = _modules()


def _imports(name, path):
    """(target module, imported name or None, line, top-level?, the source line) per import."""
    tree = ast.parse(path.read_text())
    lines = path.read_text().splitlines()
    top = {id(n) for n in tree.body}
    for n in ast.walk(tree):
        if isinstance(n, ast.Import):
            for a in n.names:
                yield a.name, None, n.lineno, id(n) in top, lines[n.lineno - 1]
        elif isinstance(n, ast.ImportFrom):
            base = n.module or ""
            if n.level:
                pkg = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
                base = ".".join(pkg[: len(pkg) - n.level + 1] + ([base] if base else []))
            for a in n.names:
                sub = f"{base}.{a.name}"
                target = sub if sub in MODULES else base
                yield target, a.name, n.lineno, id(n) in top, lines[n.lineno - 1]


def _room(mod):
    parts = mod.split(".")
    if parts[0] != "ninepool_ti":
        return parts[0]
    if len(parts) == 1 or parts[1] in ("errors", "__main__"):
        return "root" if len(parts) == 1 or parts[1] == "errors" else "cli"
    return parts[1]


def _project(target):
    return target.split(".")[0] in PACKAGES


def test_every_import_is_allowed():
    bad = []
    for mod, path in MODULES.items():
        src = _room(mod)
        for target, name, line, _, _ in _imports(mod, path):
            where = f"{path.relative_to(ROOT)}:{line} imports {target}"
            top = target.split(".")[0]
            if src == "search":
                if (
                    _project(target)
                    and top != "search"
                    or top
                    not in (
                        "search",
                        "numpy",
                        *sys.stdlib_module_names,
                    )
                ):
                    bad.append(where)
            elif src == "learn":
                if top == "ninepool_ti" and (
                    "kernels" in target or (name or "").startswith("_") or "._" in target
                ):
                    bad.append(where)
            elif top == "learn":
                bad.append(where)
            elif top == "ninepool_ti":
                dst = _room(target)
                if target != "ninepool_ti.errors" and dst not in ALLOWED[src] | {src}:
                    bad.append(f"{where} ({src} -> {dst})")
            elif top == "search" and src in ("physics", "io"):
                bad.append(where)
    assert not bad, "\n".join(bad)


def test_imports_are_at_the_top_but_optional_heavy_ones():
    bad = []
    for mod, path in MODULES.items():
        for target, _, line, top, text in _imports(mod, path):
            if top or "TYPE_CHECKING" in text:
                continue
            heavy = target.split(".")[0] in HEAVY
            if not heavy or "#" not in text:
                bad.append(f"{path.relative_to(ROOT)}:{line}: {text.strip()}")
    assert not bad, "\n".join(bad)


def test_no_import_circles():
    graph = {m: set() for m in MODULES}
    for mod, path in MODULES.items():
        for target, _, _, top, _ in _imports(mod, path):
            if top and target in MODULES and target != mod:
                graph[mod].add(target)
    # Tarjan's strongly connected components: any with two or more modules is a circle.
    index, low, stack, on, circles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in graph:
        if v not in index:
            visit(v)
    assert not circles, circles


def test_the_rules_catch_a_violation(tmp_path, monkeypatch):
    """The checker itself: a physics module importing game, and a function-level import of a
    project module, are both reported."""
    f = tmp_path / "bad.py"
    f.write_text("from ninepool_ti.game import rules\n\ndef g():\n    import ninepool_ti.io\n")
    monkeypatch.setitem(MODULES, "ninepool_ti.physics.bad", f)
    got = list(_imports("ninepool_ti.physics.bad", f))
    assert [(t, top) for t, _, _, top, _ in got] == [
        ("ninepool_ti.game.rules", True),
        ("ninepool_ti.io", False),
    ]
    assert _room("ninepool_ti.physics.bad") == "physics"
    assert "game" not in ALLOWED["physics"]
