"""The package's shape: stages import only from lower stages, no module
imports itself round a circle, and modules and functions stay small.

The stages, lowest first (README, "How the code is laid out")::

    core -> io, cad -> polyhedron -> minkowski, decompose -> exact -> export, verify -> cli

Inside ``bipcad.exact`` the sub-packages keep an order of their own, lowest first::

    select, union, faces, extrusion.py -> convolution -> the front (exact_bip, build_steps,
                                                       routes, assembly, warm)

select, union and faces never import convolution or the front, and convolution never
imports the front. Among the lowest, union uses select (membership reads
``select.combinations.halfspaces``) and faces uses neither. ``exact/extrusion.py`` sits
with them, not with the front modules beside it: it imports nothing of ``bipcad.exact``,
and convolution's ``pair_slabs`` uses its ``convex_cycles`` (the order the code has).

Imports inside functions count as much as those at the top of a module: a
deferred import is still a dependency.
"""
from __future__ import annotations

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "bipcad"
RANK = {"core": 0, "io": 1, "cad": 1, "polyhedron": 2, "minkowski": 3, "decompose": 3, "exact": 4, "export": 5,
        "verify": 5, "cli": 6}
# inside bipcad.exact (the module docstring): any other module of bipcad.exact is the front, level 2
EXACT_LEVEL = {"select": 0, "union": 0, "faces": 0, "extrusion": 0, "convolution": 1}
EXACT_FRONT = 2
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 60


def _modules() -> dict[str, pathlib.Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        if "plugins" in path.relative_to(PACKAGE).parts or "models" in path.relative_to(PACKAGE).parts:
            continue  # bipcad.plugins / bipcad.models are links to the top-level folders: checked below
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(name: str, path: pathlib.Path, known) -> set[str]:
    """The bipcad modules ``name`` imports (``from bipcad.x import y`` counts
    as ``bipcad.x.y`` when that is a module)."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            found.add(mod)
            found.update(f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in known)
    return {m for m in found if m == "bipcad" or m.startswith("bipcad.")}


def _stage(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in RANK else None


GRAPH = {name: _imports(name, path, _modules()) for name, path in _modules().items()}


def test_every_module_belongs_to_a_stage():
    loose = [m for m in GRAPH if _stage(m) is None and m not in ("bipcad", "bipcad.testing", "bipcad.__main__")]
    assert not loose, f"modules outside the stage packages: {loose}"


@pytest.mark.parametrize("module", sorted(m for m in GRAPH if _stage(m)))
def test_no_upward_or_sideways_import(module):
    stage = _stage(module)
    bad = []
    for dep in sorted(GRAPH[module]):
        other = _stage(dep)
        if dep.startswith(("bipcad.plugins", "bipcad.models")):
            bad.append(f"{dep} (plugins and models import bipcad, never the reverse)")
        elif dep == "bipcad" or other is None:
            bad.append(f"{dep} (the package's front, above every stage)")
        elif other != stage and RANK[other] >= RANK[stage]:
            bad.append(f"{dep} (stage {other}, not below {stage})")
    assert not bad, f"{module} imports " + "; ".join(bad)


def _exact_level(module: str) -> int | None:
    parts = module.split(".")
    if parts[:2] != ["bipcad", "exact"] or len(parts) < 3:
        return None  # outside bipcad.exact, or its (empty) __init__
    return EXACT_LEVEL.get(parts[2], EXACT_FRONT)


def test_exact_subpackages_import_in_order():
    bad = []
    for module in sorted(m for m in GRAPH if _exact_level(m) is not None):
        level = _exact_level(module)
        for dep in sorted(GRAPH[module]):
            other = _exact_level(dep)
            if other is not None and other > level:
                bad.append(f"{module} imports {dep} (level {other}, above its {level})")
    assert not bad, "inside bipcad.exact, select/union/faces/extrusion -> convolution -> front: " + "; ".join(bad)


def test_front_modules_do_not_import_plugins():
    for module in ("bipcad", "bipcad.testing", "bipcad.__main__"):
        bad = [d for d in GRAPH[module] if d.startswith(("bipcad.plugins", "bipcad.models"))]
        assert not bad, f"{module} imports {bad}"


def test_no_import_cycles():
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(m):
        state[m] = 1
        path.append(m)
        for d in GRAPH.get(m, ()):
            if d not in GRAPH or d == m or _is_parent(d, m):
                continue
            if state.get(d) == 1:
                raise AssertionError("import cycle: " + " -> ".join(path[path.index(d):] + [d]))
            if d not in state:
                visit(d)
        path.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)


def _is_parent(package: str, module: str) -> bool:
    # importing a submodule runs its package's __init__ first: that edge is not a cycle
    return module.startswith(package + ".")


# the package, and the top-level plugins/ and models/ (bipcad/plugins and bipcad/models link to them)
SOURCES = sorted([*PACKAGE.rglob("*.py"), *(ROOT / "plugins").rglob("*.py"), *(ROOT / "models").rglob("*.py")])


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_module_size(path):
    n = len(path.read_text().splitlines())
    assert n <= MAX_MODULE_LINES, f"{path.relative_to(ROOT)} has {n} lines (at most {MAX_MODULE_LINES})"


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_function_size(path):
    long = [f"{n.name} ({n.end_lineno - n.lineno + 1} lines, line {n.lineno})" for n in ast.walk(ast.parse(path.read_text()))
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.end_lineno - n.lineno + 1 > MAX_FUNCTION_LINES]
    assert not long, f"{path.relative_to(ROOT)}: functions over {MAX_FUNCTION_LINES} lines: {', '.join(long)}"


def _undocumented(tree) -> list[str]:
    """Public classes and functions of a module, and public methods of its public classes, without a docstring."""
    out = []
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and not node.name.startswith("_"):
            if not ast.get_docstring(node):
                out.append(f"{node.name} (line {node.lineno})")
            if isinstance(node, ast.ClassDef):
                out += [f"{node.name}.{m.name} (line {m.lineno})" for m in node.body
                        if isinstance(m, (ast.FunctionDef, ast.AsyncFunctionDef)) and not m.name.startswith("_")
                        and not ast.get_docstring(m)]
    return out


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_public_definitions_have_docstrings(path):
    missing = _undocumented(ast.parse(path.read_text()))
    assert not missing, f"{path.relative_to(ROOT)}: no docstring on {', '.join(missing)}"
