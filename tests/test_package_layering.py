"""The package's imports, function-level and ``TYPE_CHECKING`` ones included: no cycle between
modules, no private name imported across modules, and the planning layer's inner order.

The layers between subpackages are import-linter's contract (``[tool.importlinter]`` in
``pyproject.toml``, run by ``.ci/run``); these tests read every import statement of every file,
at any depth, which import-linter's graph does too but does not check for cycles inside a layer.
"""

import ast
import pathlib

import binsim_loop

PACKAGE_DIR = pathlib.Path(binsim_loop.__file__).parent
TESTS = pathlib.Path(__file__).parent

#: Cycles that remain, each a set of modules: this list only shrinks (a cycle broken must leave
#: it, a new one fails). `simulation.streaming` renders a scenario for `simulation.scene`, which
#: imports `render_scenario` back from it.
KNOWN_CYCLES: list[set] = []
#: Private names still imported across modules, as ``(importing file, module, name)``; this
#: list only shrinks too.
KNOWN_PRIVATE_IMPORTS: list[tuple] = []


def module_name(path):
    """``binsim_loop.cues.itd`` for ``.../binsim_loop/cues/itd.py`` (a package for ``__init__``)."""
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in PACKAGE_DIR.rglob("*.py")}


def imports_of(path):
    """``(module imported, names)`` for every import statement of a file, at any depth."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.append((node.module, [alias.name for alias in node.names]))
    return out


def import_graph():
    """Module → the package's modules it imports.

    ``from P import x`` is an import of the module ``P.x`` when there is one, else of ``P``
    (a package's ``__init__``, which imports its modules in turn).
    """
    graph = {}
    for name, path in MODULES.items():
        deps = set()
        for module, names in imports_of(path):
            if module not in MODULES:
                continue
            subs = {f"{module}.{n}" for n in names if f"{module}.{n}" in MODULES}
            deps |= subs or {module}
            if len(subs) < len(names):
                deps.add(module)
        graph[name] = deps - {name}
    return graph


def cycles(graph):
    """The strongly connected components of more than one module (Tarjan), as sets."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(component)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def private_imports():
    """``(file, module, name)`` of every private package name imported by the package or tests."""
    out = []
    root = PACKAGE_DIR.parent
    for path in sorted([*PACKAGE_DIR.rglob("*.py"), *TESTS.glob("*.py")]):
        for module, names in imports_of(path):
            if module == "binsim_loop" or module.startswith("binsim_loop."):
                path_name = path.relative_to(root).as_posix()
                hidden = [p for p in module.split(".") if p.startswith("_")]
                # _version and _lazy are private to the package, made for its own modules
                if hidden and module not in ("binsim_loop._version", "binsim_loop._lazy"):
                    out.append((path_name, module, ""))
                for name in names:
                    if name.startswith("_") and not name.startswith("__"):
                        out.append((path_name, module, name))
    return out


def test_the_cycle_finder_finds_a_function_level_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert cycles(graph) == [{"a", "b", "c"}]


def test_the_graph_sees_function_level_and_type_checking_imports(tmp_path):
    source = tmp_path / "m.py"
    source.write_text(
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from binsim_loop.cues.model import CueModel\n"
        "def f():\n    from binsim_loop.cues import itd\n    import binsim_loop.geometry\n"
    )
    assert imports_of(source) == [
        ("typing", ["TYPE_CHECKING"]),
        ("binsim_loop.cues.model", ["CueModel"]),
        ("binsim_loop.cues", ["itd"]),
        ("binsim_loop.geometry", []),
    ]


def test_no_import_cycle_but_the_known_ones():
    found = cycles(import_graph())
    new = [c for c in found if c not in KNOWN_CYCLES]
    assert not new, f"import cycles: {new}"
    gone = [c for c in KNOWN_CYCLES if c not in found]
    assert not gone, f"broken cycles still listed in KNOWN_CYCLES: {gone}"


def test_no_cycle_inside_cues_nor_planning():
    for component in cycles(import_graph()):
        assert not any(
            m.startswith(("binsim_loop.cues", "binsim_loop.planning")) for m in component
        )


def test_no_private_name_is_imported_across_modules_but_the_known_ones():
    found = private_imports()
    new = [f for f in found if f not in KNOWN_PRIVATE_IMPORTS]
    assert not new, f"private names imported across modules: {new}"
    gone = [f for f in KNOWN_PRIVATE_IMPORTS if f not in found]
    assert not gone, f"fixed private imports still listed in KNOWN_PRIVATE_IMPORTS: {gone}"


def test_the_optimiser_and_the_admissible_sets_know_nothing_of_rewards():
    graph = import_graph()
    inside = {
        name: {d.rpartition(".")[2] for d in deps if d.startswith("binsim_loop.planning.")}
        for name, deps in graph.items()
    }
    assert inside["binsim_loop.planning.admissible"] <= {"goal"}
    assert inside["binsim_loop.planning.optimiser"] <= {"admissible"}


def test_planning_imports_no_layer_above_it_nor_the_mixture_filter():
    for path in (PACKAGE_DIR / "planning").glob("*.py"):
        for module, _ in imports_of(path):
            assert not module.startswith(
                ("binsim_loop.simulation", "binsim_loop.cli", "binsim_loop.scenario")
            ), f"{path.name} imports {module}"
            assert module != "binsim_loop.estimation.gmukf", f"{path.name} imports {module}"
