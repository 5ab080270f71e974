"""The package's layers (issue 33): each module imports only from its own layer or below, and
no import cycle joins modules, counting module-level and function-local imports alike.

Bottom to top: the base (errors, io, units), the kernel ``core`` (knows no hydraulics), the
physics ``components``, the ``lines`` and the model files, the analyses (identification,
diagnosis, control, cushion, platform, studies, sweeps), the ``report`` (renders what it is
given), the ``commands`` (argument parsing and printing) and ``cli`` (the parser and the
error boundary). The package's ``__init__`` is the front door: it may name anything below the
report (lazily); what the modules take from it is ``__version__`` alone.

The checker is shown to fail on a planted upward import and a planted cycle in a temporary
package (:func:`test_checker_finds_a_planted_upward_import_and_a_cycle`).
"""

from __future__ import annotations

import ast
import functools
from collections.abc import Iterable, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "hydrodesign"

#: Bottom to top: a module's layer is that of the longest prefix listed. The platform's
#: geometry, kinematics and rigid-body dynamics are physics (a kernel component, used by the
#: component registry); its motion system composes components into a System, as the lines do.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("base", ("hydrodesign.errors", "hydrodesign.io", "hydrodesign.progress", "hydrodesign.units")),
    ("core", ("hydrodesign.core",)),
    ("components", ("hydrodesign.components", "hydrodesign.platform.geometry",
                    "hydrodesign.platform.kinematics", "hydrodesign.platform.dynamics")),
    ("lines", ("hydrodesign.lines", "hydrodesign.platform.motion_system")),
    ("modelfile", ("hydrodesign.modelfile",)),
    ("analyses", ("hydrodesign.identification", "hydrodesign.diagnosis", "hydrodesign.control",
                  "hydrodesign.cushion", "hydrodesign.platform", "hydrodesign.studies",
                  "hydrodesign.sweep")),
    ("front door", ("hydrodesign",)),
    ("report", ("hydrodesign.report", "hydrodesign.study")),
    ("commands", ("hydrodesign.commands",)),
    ("cli", ("hydrodesign.cli", "hydrodesign.__main__")),
)

#: What a module may take from the front door (the package's ``__init__``) without depending
#: on the layers it re-exports.
FRONT_DOOR_NAMES = frozenset({"__version__"})

#: Imports of hydrodesign/diagnosis/ that break the layers and wait for its redesign (the
#: diagnosis issue rewrites that package): (importer, imported) pairs. Empty: it has none.
DIAGNOSIS_REDESIGN_PENDING: frozenset[tuple[str, str]] = frozenset()


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(root: Path) -> dict[str, set[str]]:
    """Module → the package's modules it imports (every ``import`` and ``from ... import``
    statement, at module level or inside a function), by dotted name; ``from pkg import
    name`` counts as an import of ``pkg.name`` when that is a module, else of ``pkg``."""
    package = root.name
    files = {module_name(p, root): p for p in root.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        here = name if path.name == "__init__.py" else name.rpartition(".")[0]
        out: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                out |= {a.name for a in node.names if a.name.split(".")[0] == package}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here.split(".")[:len(here.split(".")) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if target.split(".")[0] != package:
                    continue
                names = {a.name for a in node.names}
                if target == package and names <= FRONT_DOOR_NAMES:
                    continue
                for n in names:
                    out.add(f"{target}.{n}" if f"{target}.{n}" in files else target)
        graph[name] = out - {name}
    return graph


def layer_of(module: str, layers=LAYERS) -> int:
    best, level = -1, None
    for k, (_, prefixes) in enumerate(layers):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > best:
                best, level = len(p), k
    assert level is not None, f"{module}: in no layer of tests/test_layers.py"
    return level


def upward_imports(graph: Mapping[str, Iterable[str]], layers=LAYERS) -> list[tuple[str, str]]:
    """Every (importer, imported) where the imported module is in a higher layer."""
    return [(m, t) for m, targets in sorted(graph.items()) for t in sorted(targets)
            if layer_of(t, layers) > layer_of(m, layers)]


def described(pair: tuple[str, str], layers=LAYERS) -> str:
    return " -> ".join(f"{m} ({layers[layer_of(m, layers)][0]})" for m in pair)


def cycles(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


@functools.cache
def package_graph() -> dict[str, set[str]]:
    return import_graph(ROOT)


def test_no_module_imports_from_a_higher_layer():
    bad = [p for p in upward_imports(package_graph()) if p not in DIAGNOSIS_REDESIGN_PENDING]
    assert not bad, "upward imports:\n" + "\n".join(map(described, bad))


def test_no_import_cycle():
    assert not cycles(package_graph())


def test_every_module_is_in_a_layer():
    for module in package_graph():
        layer_of(module)


def test_checker_finds_a_planted_upward_import_and_a_cycle(tmp_path):
    """A temporary package ``hydrodesign`` with a kernel module that imports the CLI inside a
    function, and two analyses that import each other: both are found."""
    pkg = tmp_path / "hydrodesign"
    for sub in ("core", "identification"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("__version__ = '0'\n")
    (pkg / "cli.py").write_text("def main():\n    pass\n")
    (pkg / "core" / "trim.py").write_text(
        "from .. import __version__\n\ndef f():\n    from ..cli import main\n")
    (pkg / "identification" / "a.py").write_text("from . import b\n")
    (pkg / "identification" / "b.py").write_text(
        "def g():\n    from hydrodesign.identification.a import x\n")
    graph = import_graph(pkg)
    assert graph["hydrodesign.core.trim"] == {"hydrodesign.cli"}  # __version__ is allowed
    assert upward_imports(graph) == [("hydrodesign.core.trim", "hydrodesign.cli")]
    assert cycles(graph) == [["hydrodesign.identification.a", "hydrodesign.identification.b"]]
