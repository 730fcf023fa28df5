"""The dependency rule of shared/DESIGN.md, checked on the source: commands (``camsim.commands``, ``camsim.cli``)
-> the application (the rest of ``camsim``) -> the stages (``renderer``, ``sensor``, ``calibrate``) -> ``optics``.
Nothing imports upwards, no stage imports another, and no modules import each other in a circle.

Every import statement counts, those inside functions too (they run as surely as the others, only later); only
the body of ``if TYPE_CHECKING:`` is left out, which never runs. A relative import is resolved against the module's
package, and ``from package import name`` names the submodule when there is one.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# Installed package -> folder (pyproject.toml's package-dir): the stages and optics sit beside camsim/.
PACKAGES = {"camsim": "camsim", "camsim.renderer": "renderer", "camsim.sensor": "sensor",
            "camsim.calibrate": "calibrate", "camsim.optics": "optics"}
STAGES = ("camsim.renderer", "camsim.sensor", "camsim.calibrate")
# Leaf utilities below every layer: they import no camsim module (the rule checks it), so any layer may use them
# without a stage depending on the application (camsim.atomic: the one temp-file-and-rename writer).
LEAVES = ("camsim.atomic",)


def _modules() -> dict[str, Path]:
    out = {}
    for package, folder in PACKAGES.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = [p for p in path.relative_to(ROOT / folder).with_suffix("").parts if p != "__init__"]
            out[".".join([package, *parts])] = path
    return out


MODULES = _modules()


def _runtime_imports(tree: ast.AST):
    """Import nodes outside ``if TYPE_CHECKING:`` blocks."""
    skipped = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            skipped.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    return [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom)) and id(n) not in skipped]


def _known(name: str) -> str | None:
    """The camsim module ``name`` refers to (itself, or the closest package above it), None outside camsim."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _targets(module: str, node) -> list[str]:
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        base = module.split(".")
        if MODULES[module].name != "__init__.py":
            base = base[:-1]
        if node.level:
            base = base[:len(base) - node.level + 1]
        else:
            base = []
        root = ".".join(base + ([node.module] if node.module else []))
        names = [f"{root}.{a.name}" if f"{root}.{a.name}" in MODULES else root for a in node.names]
    return [t for t in map(_known, names) if t is not None and t != module]


def _graph() -> dict[str, set[str]]:
    return {m: {t for node in _runtime_imports(ast.parse(p.read_text(encoding="utf-8"))) for t in _targets(m, node)}
            for m, p in MODULES.items()}


def layer(module: str) -> tuple[int, str]:
    """(rank, group): 3 commands, 2 application, 1 a stage (the group names which), 0 optics, -1 a leaf."""
    if module in LEAVES:
        return -1, "leaf"
    if module == "camsim.cli" or module.startswith("camsim.commands"):
        return 3, "commands"
    for stage in STAGES:
        if module == stage or module.startswith(stage + "."):
            return 1, stage
    if module == "camsim.optics" or module.startswith("camsim.optics."):
        return 0, "optics"
    return 2, "application"


def violations(graph: dict[str, set[str]]) -> list[str]:
    out = []
    for module, targets in sorted(graph.items()):
        (rank, group) = layer(module)
        for target in sorted(targets):
            t_rank, t_group = layer(target)
            if target == "camsim" and rank < 2:
                out.append(f"{module} imports the camsim package (the application)")
            elif t_rank > rank:
                out.append(f"{module} imports upwards: {target}")
            elif rank == t_rank == 1 and group != t_group:
                out.append(f"{module} imports another stage: {target}")
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on_stack, stack, found, counter = {}, {}, set(), [], [], [0]
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter[0]
        counter[0] += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter[0]
                    counter[0] += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return sorted(found)


def test_every_package_folder_is_scanned():
    assert all((ROOT / folder / "__init__.py").is_file() for folder in PACKAGES.values())
    assert len(MODULES) > 100 and "camsim.commands.run" in MODULES and "camsim.optics.poses" in MODULES


def test_nothing_imports_upwards_or_across_stages():
    assert violations(_graph()) == []


def test_no_import_cycles():
    assert cycles(_graph()) == []


@pytest.mark.parametrize("graph, expected", [
    ({"camsim.optics.a": {"camsim.sensor.b"}, "camsim.sensor.b": set()}, ["camsim.optics.a imports upwards"]),
    ({"camsim.sensor.b": {"camsim.calibrate.c"}, "camsim.calibrate.c": set()}, ["imports another stage"]),
    ({"camsim.engine": {"camsim.commands.run"}, "camsim.commands.run": set()}, ["camsim.engine imports upwards"]),
    ({"camsim.calibrate.c": {"camsim"}, "camsim": set()}, ["imports the camsim package"]),
    ({"camsim.commands.run": {"camsim.engine"}, "camsim.engine": {"camsim.sensor.b"}, "camsim.sensor.b": set()}, []),
    ({"camsim.calibrate.c": {"camsim.atomic"}, "camsim.optics.o": {"camsim.atomic"}, "camsim.atomic": set()}, []),
    ({"camsim.atomic": {"camsim.optics.o"}, "camsim.optics.o": set()}, ["camsim.atomic imports upwards"]),
])
def test_the_rule_finds_what_it_must(graph, expected):
    found = violations(graph)
    assert len(found) == len(expected) and all(e in f for e, f in zip(expected, found)), found


def test_the_cycle_finder_finds_circles_of_any_length():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e"}, "f": {"g"}, "g": {"f"}}
    assert cycles(graph) == [["a", "b", "c"], ["f", "g"]]


def test_imports_inside_functions_count_and_type_checking_ones_do_not():
    tree = ast.parse("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .assemble import Assembly\n"
                     "def f():\n    from .commands.run import main\n")
    names = [t for node in _runtime_imports(tree) for t in _targets("camsim.engine", node)]
    assert names == ["camsim.commands.run"]
