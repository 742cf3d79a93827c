"""The package's import graph has no cycles, counting imports inside functions.

Every ``import`` and ``from ... import`` statement of every module under ``src/motioncue`` is
read with :mod:`ast` (wherever it stands: top level, function body, ``try``), relative imports
are resolved against the module's package, and ``from pkg import name`` counts as an import of
``pkg.name`` when that is a module. Imports under ``if TYPE_CHECKING:`` never run and are skipped.
A cycle (a strongly connected component of more than one module, or a module importing itself)
fails the test with the modules in it. The layer rule of ``docs/architecture.md`` (a module
imports only from its own layer or lower ones) is checked on the same graph, and so is the
800-line limit of a module.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "motioncue"


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted((SRC / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _import_nodes(tree: ast.AST):
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _is_type_checking(node):
            stack.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        stack.extend(ast.iter_child_nodes(node))


def _targets(name: str, path: Path, node, modules) -> set[str]:
    is_package = path.name == "__init__.py"
    if isinstance(node, ast.Import):
        found = set()
        for alias in node.names:
            # "import a.b.c" imports a, a.b and a.b.c; the deepest module inside the package counts
            parts = alias.name.split(".")
            for k in range(len(parts), 0, -1):
                if ".".join(parts[:k]) in modules:
                    found.add(".".join(parts[:k]))
                    break
        return found
    if node.level:
        base = name.split(".") if is_package else name.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        origin = ".".join(base + ([node.module] if node.module else []))
    else:
        origin = node.module or ""
    found = set()
    for alias in node.names:
        sub = f"{origin}.{alias.name}"
        if sub in modules:
            found.add(sub)
        elif origin in modules:
            found.add(origin)
    return found


def import_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports (anywhere in its source)."""
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        edges = set()
        for node in _import_nodes(tree):
            edges |= _targets(name, path, node, modules)
        graph[name] = edges
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with a cycle (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1 or node in graph.get(node, ()):
                        found.append(sorted(component))
    return found


def test_the_cycle_finder_finds_a_known_cycle():
    """An independent check of the finder on a hand-made graph: a->b->c->a, c->d, d->d, e."""
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": {"d"}, "e": set()}
    assert sorted(cycles(graph)) == [["a", "b", "c"], ["d"]]


def test_relative_imports_are_resolved():
    graph = import_graph()
    # registry.py: "from .._validate import choice"; cli.py: "from .errors import MotioncueError"
    assert "motioncue._validate" in graph["motioncue.cueing.registry"]
    assert "motioncue.errors" in graph["motioncue.cli"]


def test_no_import_cycles():
    found = cycles(import_graph())
    assert not found, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in found)


#: The layers of docs/architecture.md, lowest first; a module belongs to the first prefix it
#: matches (the package ``motioncue`` itself imports nothing eagerly: its names load lazily).
LAYERS = (
    ("core", ("motioncue", "motioncue.errors", "motioncue._validate", "motioncue._json",
              "motioncue._acados", "motioncue.frames", "motioncue.lti", "motioncue.protocol",
              "motioncue.metrics")),
    ("models", ("motioncue.vestibular", "motioncue.platform", "motioncue.scenarios")),
    ("harness parts", ("motioncue.reference", "motioncue.emulator", "motioncue.limiter")),
    ("mca", ("motioncue.cueing",)),
    ("closed loop", ("motioncue.simulation", "motioncue.tables", "motioncue.plots")),
    ("studies", ("motioncue.compare", "motioncue.report", "motioncue.study", "motioncue.bench",
                 "motioncue.tune")),
    ("server", ("motioncue.server",)),
    ("cli", ("motioncue.cli",)),
)


def layer_of(module: str) -> int:
    best, rank = -1, None
    for k, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > best:
                best, rank = len(p), k
    assert rank is not None, f"{module} is in no layer of docs/architecture.md"
    return rank


def test_every_module_is_in_a_layer_and_listed_in_architecture_md():
    text = (SRC.parent / "docs" / "architecture.md").read_text()
    missing = []
    for name, path in _modules().items():
        layer_of(name)
        rel = path.relative_to(SRC / PACKAGE).as_posix()
        if rel not in text:
            missing.append(rel)
    assert not missing, f"modules not listed in docs/architecture.md: {missing}"


def test_imports_never_go_up_a_layer():
    bad = [f"{m} ({LAYERS[layer_of(m)][0]}) imports {t} ({LAYERS[layer_of(t)][0]})"
           for m, targets in import_graph().items() for t in sorted(targets) if layer_of(t) > layer_of(m)]
    assert not bad, "imports up the layers:\n" + "\n".join(bad)


@pytest.mark.parametrize("name", sorted(_modules()))
def test_no_module_over_800_lines(name):
    lines = len(_modules()[name].read_text().splitlines())
    assert lines <= 800, f"{name}: {lines} lines"


def test_every_relative_import_resolves():
    """A relative import names an existing module or package (a moved module cannot hide)."""
    modules = _modules()
    bad = []
    for name, path in modules.items():
        for node in _import_nodes(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level and not _targets(name, path, node, modules):
                bad.append(f"{name}: line {node.lineno}: from {'.' * node.level}{node.module or ''} import ...")
    assert not bad, "\n".join(bad)
