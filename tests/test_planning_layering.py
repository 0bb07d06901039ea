"""The planning layer's imports, function-level ones included: no cycle, no private name across
modules, and the optimiser and the admissible sets below the rewards."""

import ast
import pathlib

import binsim_loop.planning

PLANNING = pathlib.Path(binsim_loop.planning.__file__).parent
PACKAGE = "binsim_loop.planning"


def imports_of(path):
    """``(module imported, names)`` for every import statement of a file, at any depth."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.append((node.module, [alias.name for alias in node.names]))
    return out


def planning_graph():
    """Module → the planning modules it imports (``from binsim_loop.planning import x`` too)."""
    modules = {p.stem for p in PLANNING.glob("*.py") if p.stem != "__init__"}
    graph = {}
    for name in modules:
        deps = set()
        for module, names in imports_of(PLANNING / f"{name}.py"):
            if module == PACKAGE:
                deps |= {n for n in names if n in modules}
            elif module.startswith(PACKAGE + "."):
                deps.add(module.split(".")[2])
        graph[name] = deps
    return graph


def test_no_import_cycle_in_planning():
    graph = planning_graph()
    done, on_path = set(), []

    def visit(node):
        if node in on_path:
            raise AssertionError("import cycle: " + " -> ".join(on_path + [node]))
        if node in done:
            return
        on_path.append(node)
        for dep in sorted(graph[node]):
            visit(dep)
        on_path.pop()
        done.add(node)

    for node in sorted(graph):
        visit(node)


def test_no_private_planning_name_is_imported_across_modules():
    # planning's own modules, and the tests: they go through public names
    for path in [*PLANNING.glob("*.py"), *pathlib.Path(__file__).parent.glob("test_*.py")]:
        for module, names in imports_of(path):
            if module.startswith(PACKAGE):
                private = [n for n in names if n.startswith("_")]
                assert not private, f"{path.name} imports {private} from {module}"


def test_the_optimiser_and_the_admissible_sets_know_nothing_of_rewards():
    graph = planning_graph()
    assert graph["admissible"] <= {"goal"}
    assert graph["optimiser"] <= {"admissible"}


def test_planning_imports_no_layer_above_it_nor_the_mixture_filter():
    for path in PLANNING.glob("*.py"):
        for module, _ in imports_of(path):
            assert not module.startswith(
                ("binsim_loop.simulation", "binsim_loop.cli", "binsim_loop.scenario")
            ), f"{path.name} imports {module}"
            assert module != "binsim_loop.estimation.gmukf", f"{path.name} imports {module}"
