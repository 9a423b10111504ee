"""The import graph of the packages obeys the architecture (docs/packages.md).

Every ``*.py`` module of the Python packages under ``ros2_ws/src`` is parsed (``ast``: every
import, at the top, inside functions and under ``TYPE_CHECKING``), and the graph of the
imports between our modules is checked:

- no cycle between modules, not even one a type hint makes;
- the planning core (``probe_planner.core``) imports no ``argparse`` and nothing above it:
  only its own modules and ``probe_common``'s ROS-free ones;
- no module imports another module's ``_private`` name;
- only the simulator itself, ``probe_cell``'s simulator wiring (``probe_cell.cell``) and
  the tooling (``probe_tools``) import ``probe_driver_sim``.

Each rule is also run on a small made-up graph that breaks it, so a rule that cannot fail
fails here.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "ros2_ws" / "src"
#: Modules that may import the simulator, besides its own (prefixes of dotted names).
SIMULATOR_USERS = ("probe_driver_sim", "probe_cell.cell", "probe_tools")
#: What the planning core may import of our packages (prefixes of dotted names).
CORE_MAY_IMPORT = ("probe_planner.core", "probe_common")
#: ``probe_common``'s layer that imports ROS: not for the core.
COMMON_ROS = "probe_common.ros"


def _module_files() -> dict[str, Path]:
    """{dotted module name: file} of every module (packages as their ``__init__``)."""
    out = {}
    for setup in sorted(SRC.glob("*/setup.py")):
        package = setup.parent / setup.parent.name
        if not package.is_dir():
            continue
        for path in sorted(package.rglob("*.py")):
            parts = path.relative_to(setup.parent).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


MODULES = _module_files()


def _resolve(module: str, name: str | None, known) -> str:
    """The module an import names: ``module.name`` when that is a module, else ``module``."""
    if name is not None and f"{module}.{name}" in known:
        return f"{module}.{name}"
    return module


@functools.cache
def _import_statements(source: str) -> tuple[ast.Import | ast.ImportFrom, ...]:
    """Every import statement of ``source`` (parsed once: each rule walks every module)."""
    nodes = ast.walk(ast.parse(source))
    return tuple(n for n in nodes if isinstance(n, (ast.Import, ast.ImportFrom)))


def imports_of(name: str, source: str, known) -> list[tuple[str, str | None, int]]:
    """(imported module, imported name or None, line) of every import in ``source``.

    ``name`` is the importing module's dotted name (for relative imports); ``known`` the
    set of our module names (``from pkg import module`` names the module).
    """
    package = name if MODULES.get(name, Path()).name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in _import_statements(source):
        if isinstance(node, ast.Import):
            out += [(a.name, None, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")
                parent = parent[: len(parent) - node.level + 1]
                base = ".".join([*parent, *([base] if base else [])])
            for a in node.names:
                out.append((_resolve(base, a.name, known), a.name, node.lineno))
    return out


def _graph(sources: dict[str, str]) -> dict[str, set[str]]:
    known = set(sources)
    graph = {}
    for name, source in sources.items():
        targets = {m for m, _, _ in imports_of(name, source, known) if m in known and m != name}
        graph[name] = targets
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on_stack, stack, out = {}, {}, set(), [], []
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
                        out.append(sorted(component))
    return out


def core_violations(sources: dict[str, str]) -> list[str]:
    """Imports of the planning core that are argparse or above the core."""
    known = set(sources)
    out = []
    for name, source in sources.items():
        if not (name == "probe_planner.core" or name.startswith("probe_planner.core.")):
            continue
        for module, _, line in imports_of(name, source, known):
            top = module.split(".")[0]
            ours = top.startswith("probe_")
            above = ours and not module.startswith(CORE_MAY_IMPORT)
            if top == "argparse" or above or module.startswith(COMMON_ROS):
                out.append(f"{name}:{line} imports {module}")
    return out


def private_imports(sources: dict[str, str]) -> list[str]:
    """``from module import _name`` of another module's private name."""
    known = set(sources)
    out = []
    for name, source in sources.items():
        for module, imported, line in imports_of(name, source, known):
            private = imported is not None and imported.startswith("_")
            if private and module.split(".")[0].startswith("probe_") and module != name:
                out.append(f"{name}:{line} imports {module}.{imported}")
    return out


def simulator_imports(sources: dict[str, str]) -> list[str]:
    """Imports of ``probe_driver_sim`` from modules that may not use the simulator."""
    known = set(sources)
    out = []
    for name, source in sources.items():
        if name.startswith(SIMULATOR_USERS):
            continue
        for module, _, line in imports_of(name, source, known):
            if module.split(".")[0] == "probe_driver_sim":
                out.append(f"{name}:{line} imports {module}")
    return out


@pytest.fixture(scope="module")
def sources() -> dict[str, str]:
    return {name: path.read_text() for name, path in MODULES.items()}


def test_every_package_is_walked(sources):
    tops = {name.split(".")[0] for name in sources}
    expected = {"probe_common", "probe_planner", "probe_driver", "probe_driver_sim"}
    assert expected | {"probe_executive", "probe_cell", "probe_tools"} <= tops
    assert "probe_planner.core.planner" in sources


def test_no_import_cycle_between_modules(sources):
    assert cycles(_graph(sources)) == []


def test_the_core_imports_no_argparse_and_nothing_above_it(sources):
    assert core_violations(sources) == []


def test_no_module_imports_another_modules_private_name(sources):
    assert private_imports(sources) == []


def test_only_the_simulator_wiring_and_the_tooling_import_the_simulator(sources):
    assert simulator_imports(sources) == []


# -- each rule fails on a graph that breaks it -------------------------------------------------


def test_a_cycle_is_found_even_through_a_type_hint():
    made_up = {
        "probe_x.a": "from probe_x.b import B\n",
        "probe_x.b": (
            "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from probe_x import a\n"
        ),
        "probe_x.c": "import probe_x.a\n",
    }
    assert cycles(_graph(made_up)) == [["probe_x.a", "probe_x.b"]]


def test_argparse_and_upward_imports_in_the_core_are_found():
    made_up = {
        "probe_planner.core.m": (
            "import argparse\nfrom probe_planner import node\nfrom probe_common.ros import dds\n"
            "from probe_common.rotations import geodesic_angle\n"
        ),
        "probe_planner.node": "",
        "probe_common.ros.dds": "",
        "probe_common.rotations": "",
    }
    found = core_violations(made_up)
    assert [v.split(" imports ")[1] for v in found] == [
        "argparse",
        "probe_planner.node",
        "probe_common.ros.dds",
    ]


def test_a_private_import_is_found():
    made_up = {"probe_x.a": "from probe_x.b import _helper, public\n", "probe_x.b": ""}
    assert private_imports(made_up) == ["probe_x.a:1 imports probe_x.b._helper"]


def test_a_simulator_import_outside_the_wiring_is_found():
    made_up = {
        "probe_executive.core": "from probe_driver_sim.plan_records import DriverPlan\n",
        "probe_cell.cell": "from probe_driver_sim.node import DriverSimNode\n",
        "probe_tools.closed_loop": "import probe_driver_sim.driver\n",
    }
    assert simulator_imports(made_up) == [
        "probe_executive.core:1 imports probe_driver_sim.plan_records"
    ]
