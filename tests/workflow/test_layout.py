"""The package layout: imports point one way (cli -> report -> discrepancy -> analysis ->
campaign -> scenario -> engine), with no cycle, and every sub-package says its job."""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAYERS = ["cli", "report", "discrepancy", "analysis", "campaign", "interop", "scenario"]
# interop (Yade export and records) reads engine scenes and scenario settings, and is read by
# nothing below the report
RANK = {name: i for i, name in enumerate(LAYERS)}


def modules():
    """(dotted name, path) of every module of the engine and workflow packages."""
    for top in ("engine", "workflow"):
        for path in sorted((ROOT / top).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            parts = parts[:-1] if parts[-1] == "__init__" else parts
            yield "soilbin." + ".".join(parts), path


def imports(name, path):
    """Dotted names of the soilbin modules ``name`` imports (anywhere in the file)."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module or ""
            if target.startswith("soilbin"):
                if node.module:  # "from . import x" imports x, not the package's own code
                    found.add(target)
                found.update(f"{target}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("soilbin"))
    return found


def _layer(name):
    parts = name.split(".")
    if parts[1] == "engine":
        return len(LAYERS)  # below every workflow layer
    return RANK.get(parts[2]) if len(parts) > 2 else None


def test_imports_point_down_and_the_engine_imports_no_workflow():
    known = dict(modules())
    upward = []
    for name, path in known.items():
        mine = _layer(name)
        for target in imports(name, path):
            if target not in known:
                continue  # a name imported from a module, not a module
            theirs = _layer(target)
            if name.startswith("soilbin.engine") and target.startswith("soilbin.workflow"):
                upward.append(f"{name} -> {target}")
            elif mine is not None and theirs is not None and theirs < mine:
                upward.append(f"{name} -> {target}")
    assert not upward, "upward imports:\n" + "\n".join(sorted(upward))


def test_no_import_cycle():
    known = dict(modules())
    graph = {n: {t for t in imports(n, p) if t in known and t != n} for n, p in known.items()}
    state, stack = {}, []

    def visit(n):
        state[n] = "open"
        stack.append(n)
        for t in sorted(graph[n]):
            if state.get(t) == "open":
                pytest.fail("import cycle: " + " -> ".join(stack[stack.index(t):] + [t]))
            if t not in state:
                visit(t)
        stack.pop()
        state[n] = "done"

    for n in sorted(graph):
        if n not in state:
            visit(n)


def test_every_sub_package_opens_with_a_docstring_of_its_job():
    inits = sorted((ROOT / "workflow").glob("*/__init__.py")) + sorted(
        (ROOT / "engine").glob("*/__init__.py"))
    assert len(inits) >= 9, inits
    for init in inits:
        doc = ast.get_docstring(ast.parse(init.read_text()))
        assert doc and 1 <= len(doc.splitlines()) <= 4, init
