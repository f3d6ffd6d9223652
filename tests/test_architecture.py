"""Static checks of the package's structure, read with `ast` (nothing is imported).

The module graph has one node per file under cobra_drake/ (a package's `__init__.py` is the
package's module) and one edge per `import` / `from ... import ...` that targets a
cobra_drake module, wherever the statement sits (module level, functions, `if` blocks).
`from pkg import name` points at `pkg.name` when that is a module, else at `pkg`.
"""

import ast
from collections import defaultdict
from dataclasses import dataclass
from functools import cache
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "cobra_drake"
PACKAGE_DIR = REPO / PACKAGE

# Lower layers know nothing of higher ones; modules of the same rank may import each other.
LAYER_RANK = {
    "errors": 0,
    "constants": 0,
    "kinematics": 0,
    "config": 1,
    "robot": 2,
    "systems": 3,
    "station": 4,
    "run": 5,
    "analysis": 6,
    "studies": 7,
    "cli": 8,
}
TOP_LEVEL_RANK = 0  # cobra_drake/__init__.py


@dataclass(frozen=True)
class Import:
    source: str  # importing module
    target: str  # imported cobra_drake module
    names: tuple[str, ...]  # names of a `from ... import`, else ()
    from_module: str  # the absolute `from` module of a `from ... import`, else ""
    file: str  # repo-relative path of the importing file
    line: int
    deferred: bool  # inside a function: runs at call time, not at import time

    def where(self) -> str:
        return f"{self.file}:{self.line}" + (" (in a function)" if self.deferred else "")


# ---------------------------------------------------------------------------- the graph


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@cache
def modules() -> dict[str, Path]:
    found = {
        module_name(p): p for p in sorted(PACKAGE_DIR.rglob("*.py")) if "__pycache__" not in p.parts
    }
    assert found, f"no modules under {PACKAGE_DIR}"
    return found


@cache
def parsed(path: Path) -> ast.Module:
    try:
        return ast.parse(path.read_text(), filename=str(path))
    except SyntaxError as e:
        raise AssertionError(f"{path.relative_to(REPO)} does not parse: {e}") from e


def _resolve(dotted: str) -> str:
    """The longest prefix of `dotted` that is a module of the package."""
    parts = dotted.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        if candidate in modules():
            return candidate
    return dotted


def _is_ours(dotted: str) -> bool:
    return dotted == PACKAGE or dotted.startswith(PACKAGE + ".")


def _deferred_imports(tree: ast.AST) -> set[int]:
    """Ids of the import nodes that sit inside a function body."""
    inside: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            for sub in ast.walk(node):
                if isinstance(sub, ast.Import | ast.ImportFrom):
                    inside.add(id(sub))
    return inside


@cache
def imports() -> tuple[Import, ...]:
    found: list[Import] = []
    for source, path in modules().items():
        tree = parsed(path)
        deferred = _deferred_imports(tree)
        file = str(path.relative_to(REPO))
        is_package = path.name == "__init__.py"
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if _is_ours(alias.name):
                        found.append(
                            Import(
                                source,
                                _resolve(alias.name),
                                (),
                                "",
                                file,
                                node.lineno,
                                id(node) in deferred,
                            )
                        )
            elif isinstance(node, ast.ImportFrom):
                if node.level:  # relative: from . import x / from ..y import z
                    package = source if is_package else source.rpartition(".")[0]
                    base_parts = package.split(".")
                    if node.level > 1:
                        base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                    base = ".".join(base_parts + ([node.module] if node.module else []))
                else:
                    base = node.module or ""
                if not _is_ours(base):
                    continue
                names = tuple(alias.name for alias in node.names)
                targets = {
                    f"{base}.{n}" if f"{base}.{n}" in modules() else _resolve(base) for n in names
                }
                for target in sorted(targets):
                    found.append(
                        Import(source, target, names, base, file, node.lineno, id(node) in deferred)
                    )
    return tuple(found)


def import_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {m: set() for m in modules()}
    for imp in imports():
        if imp.target != imp.source:
            graph[imp.source].add(imp.target)
    return graph


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One shortest cycle (as [a, b, ..., a]) per strongly connected component that has one."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    counter = 0

    def strongconnect(root: str) -> None:  # Tarjan, iterative (deep graphs stay safe)
        nonlocal counter
        work = [(root, iter(sorted(graph.get(root, ()))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, successors = work[-1]
            advanced = False
            for succ in successors:
                if succ not in index:
                    index[succ] = low[succ] = counter
                    counter += 1
                    stack.append(succ)
                    on_stack.add(succ)
                    work.append((succ, iter(sorted(graph.get(succ, ())))))
                    advanced = True
                    break
                if succ in on_stack:
                    low[node] = min(low[node], index[succ])
            if advanced:
                continue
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
                components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            strongconnect(node)

    cycles = []
    for component in sorted(components):
        members = set(component)
        start = component[0]
        if len(component) == 1 and start not in graph.get(start, ()):
            continue
        # Breadth-first search inside the component for the shortest way back to `start`.
        parents: dict[str, str] = {}
        frontier = [start]
        seen = {start}
        closing = None
        while frontier and closing is None:
            nxt = []
            for node in frontier:
                for succ in sorted(graph.get(node, ())):
                    if succ == start:
                        closing = node
                        break
                    if succ in members and succ not in seen:
                        seen.add(succ)
                        parents[succ] = node
                        nxt.append(succ)
                if closing is not None:
                    break
            frontier = nxt
        path = [closing]
        while path[-1] != start:
            path.append(parents[path[-1]])
        cycles.append([*reversed(path), start])
    return cycles


def rank(module: str) -> int | None:
    if module == PACKAGE:
        return TOP_LEVEL_RANK
    return LAYER_RANK.get(module.split(".")[1])


# ---------------------------------------------------------------------------- the checks


def test_cycle_finder_finds_a_planted_cycle():
    acyclic = {"a": {"b", "c"}, "b": {"c"}, "c": set(), "d": {"a"}}
    assert find_cycles(acyclic) == []
    planted = {**acyclic, "c": {"e"}, "e": {"a"}}  # a -> c -> e -> a (and a -> b -> c)
    assert find_cycles(planted) == [["a", "c", "e", "a"]]
    assert find_cycles({"x": {"x"}}) == [["x", "x"]]
    two = {"p": {"q"}, "q": {"p"}, "r": {"s"}, "s": {"t"}, "t": {"r"}}
    assert find_cycles(two) == [["p", "q", "p"], ["r", "s", "t", "r"]]


def test_graph_reader_resolves_imports():
    graph = import_graph()
    assert PACKAGE in graph and f"{PACKAGE}.cli.main" in graph
    assert any(imp.target != PACKAGE for imp in imports()), "no package imports were read"


def _reversed(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    back: dict[str, set[str]] = defaultdict(set)
    for node, succs in graph.items():
        for succ in succs:
            back[succ].add(node)
    return back


def _reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, todo = {start}, [start]
    while todo:
        for succ in graph.get(todo.pop(), ()):
            if succ not in seen:
                seen.add(succ)
                todo.append(succ)
    return seen


def test_no_import_cycles():
    graph = import_graph()
    cycles = find_cycles(graph)
    if not cycles:
        return
    by_edge = defaultdict(list)
    for imp in imports():
        by_edge[imp.source, imp.target].append(imp.where())
    lines = []
    for cycle in cycles:
        lines.append(" -> ".join(cycle))
        for a, b in zip(cycle, cycle[1:]):
            lines.append(f"    {a} -> {b}: {', '.join(by_edge[a, b])}")
        group = _reachable(graph, cycle[0]) & _reachable(_reversed(graph), cycle[0])
        if len(group) > len(cycle) - 1:
            lines.append(f"    (the same cycle group also holds: {', '.join(sorted(group))})")
    raise AssertionError(
        f"{len(cycles)} import cycle(s) between modules (one shortest cycle "
        "per strongly connected group):\n" + "\n".join(lines)
    )


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def test_no_private_names_imported_across_modules():
    offenders = sorted(
        {
            f"{imp.where()}: from {imp.from_module} import {name}"
            for imp in imports()
            if imp.names and imp.target != imp.source
            for name in imp.names
            if _is_private(name)
        }
    )
    assert not offenders, (
        "private names (leading underscore) imported from other modules; "
        "make them public or move them:\n" + "\n".join(offenders)
    )


def test_every_module_belongs_to_a_layer():
    unranked = sorted({m for m in modules() if rank(m) is None})
    assert not unranked, (
        f"modules outside the layers {sorted(LAYER_RANK)} (add the layer to LAYER_RANK): {unranked}"
    )


def test_lower_layers_do_not_import_higher_layers():
    offenders = []
    for imp in imports():
        mine, theirs = rank(imp.source), rank(imp.target)
        if mine is None or theirs is None:
            continue  # reported by test_every_module_belongs_to_a_layer
        if theirs > mine:
            offenders.append(
                f"{imp.where()}: {imp.source} (rank {mine}) imports {imp.target} (rank {theirs})"
            )
    assert not offenders, "imports from a higher layer:\n" + "\n".join(offenders)


def test_systems_do_not_build_diagrams():
    """systems/ holds LeafSystems; wiring them with a DiagramBuilder belongs to the station."""
    offenders = []
    for module, path in modules().items():
        if not module.startswith(f"{PACKAGE}.systems."):
            continue
        file = path.relative_to(REPO)
        for node in ast.walk(parsed(path)):
            if isinstance(node, ast.ImportFrom) and any(
                alias.name == "DiagramBuilder" for alias in node.names
            ):
                offenders.append(f"{file}:{node.lineno}: from {node.module} import DiagramBuilder")
            elif isinstance(node, ast.Attribute) and node.attr == "DiagramBuilder":
                offenders.append(f"{file}:{node.lineno}: {ast.unparse(node)}")
    assert not offenders, "DiagramBuilder used under cobra_drake/systems/:\n" + "\n".join(offenders)
