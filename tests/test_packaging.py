"""The packaging: what the package imports is declared, and the wheel holds the package, the
KEMAR sets and the scenarios, and no research script.

The configuration is read from ``pyproject.toml`` and checked against the checkout's files; the
slow test builds the wheel (``pip wheel``, a few seconds) and lists it.
"""

import ast
import importlib.metadata
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
SETUPTOOLS = PYPROJECT["tool"]["setuptools"]
PACKAGE_DIR = ROOT / "binsim_loop"


def requirement_names(requirements):
    """Normalised distribution names of requirement strings; ``dask[distributed]`` names both
    ``dask`` and ``distributed`` (the extra that installs the distribution of that name)."""
    names = set()
    for requirement in requirements:
        match = re.match(r"\s*([A-Za-z0-9_.-]+)\s*(?:\[([^\]]*)\])?", requirement)
        names.add(normalise(match.group(1)))
        names |= {normalise(extra) for extra in (match.group(2) or "").split(",") if extra}
    return names


def normalise(name):
    return re.sub(r"[-_.]+", "-", name).lower()


def third_party_imports():
    """``{top-level module: lazy}`` of the package's imports outside the standard library;
    ``lazy`` when every import of it is inside a function."""
    found = {}
    for path in PACKAGE_DIR.rglob("*.py"):
        tree = ast.parse(path.read_text())
        in_function = {
            id(node)
            for function in ast.walk(tree)
            if isinstance(function, ast.FunctionDef | ast.AsyncFunctionDef)
            for node in ast.walk(function)
        }
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                modules = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                modules = [node.module]
            else:
                continue
            for module in modules:
                top = module.split(".")[0]
                if top in sys.stdlib_module_names or top in ("binsim_loop", "__future__"):
                    continue
                found[top] = found.get(top, True) and id(node) in in_function
    return found


def test_what_the_package_imports_is_declared():
    required = requirement_names(PYPROJECT["project"]["dependencies"])
    optional = set()
    for extra in PYPROJECT["project"]["optional-dependencies"].values():
        optional |= requirement_names(extra)
    distributions = importlib.metadata.packages_distributions()
    imports = third_party_imports()
    assert {"numpy", "netCDF4", "av"} <= set(imports)  # the walk sees the imports
    for module, lazy in imports.items():
        names = {normalise(d) for d in distributions.get(module, [module])}
        if lazy:
            assert names & (required | optional), f"{module} is imported but not declared"
        else:
            # imported with the package: a required dependency, not an extra's
            assert names & required, f"{module} is imported at module level but not required"


def test_every_package_folder_is_a_listed_package():
    folders = {p.parent for p in PACKAGE_DIR.rglob("*.py") if "__pycache__" not in p.parts}
    listed = set(SETUPTOOLS["packages"])
    for folder in folders:
        name = ".".join(folder.relative_to(ROOT).parts)
        assert name in listed, f"{name} is not in [tool.setuptools] packages"


def data_packages_of_the_build_step():
    """``DATA_PACKAGES`` of the build step that ``[tool.setuptools.cmdclass]`` names."""
    target = SETUPTOOLS["cmdclass"]["build_py"]
    module, _, cls = target.rpartition(".")
    path = ROOT / Path(*module.split(".")).with_suffix(".py")
    tree = ast.parse(path.read_text())
    assert any(isinstance(n, ast.ClassDef) and n.name == cls for n in tree.body), target
    for node in tree.body:
        if isinstance(node, ast.Assign) and node.targets[0].id == "DATA_PACKAGES":
            return set(ast.literal_eval(node.value))
    raise AssertionError(f"{path} defines no DATA_PACKAGES")


def expected_data_files():
    """Checkout file → its path in the wheel: the SOFA sets and the scenarios."""
    files = {p: f"binsim_loop/_hrir_data/{p.name}" for p in (ROOT / "hrir").glob("*.sofa")}
    for pattern in ("*.toml", "*.wav"):
        files |= {p: f"binsim_loop/_scenarios/{p.name}" for p in (ROOT / "scenarios").glob(pattern)}
    return files


def test_the_data_folders_ship_their_data_and_no_script():
    mapped = SETUPTOOLS["package-dir"]
    # every package mapped onto a folder outside binsim_loop/ is a data package, whose
    # modules the build step leaves out
    assert data_packages_of_the_build_step() == set(mapped)
    assert {"hrir", "scenarios"} == set(mapped.values())
    for package, folder in mapped.items():
        patterns = SETUPTOOLS["package-data"][package]
        assert not any(p.endswith(".py") for p in patterns)
        assert any((ROOT / folder).glob("*.py")), "the check would pass on a folder of data"
    # the KEMAR sets and the scenarios match the data patterns
    for path in expected_data_files():
        package = {"hrir": "binsim_loop._hrir_data", "scenarios": "binsim_loop._scenarios"}
        patterns = SETUPTOOLS["package-data"][package[path.parent.name]]
        assert any(path.match(p) for p in patterns), path
    assert (ROOT / "hrir" / "mit_kemar_normal_pinna.sofa") in expected_data_files()
    assert (ROOT / "scenarios" / "paper_fig2.toml") in expected_data_files()


@pytest.mark.slow
def test_the_built_wheel_holds_the_package_the_sets_and_the_scenarios_only(tmp_path):
    source = tmp_path / "source"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("binsim_loop", "hrir", "scenarios", "tools"):
        shutil.copytree(ROOT / name, source / name, ignore=ignore)
    out = tmp_path / "wheel"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "-q", "-w", str(out)],
        check=True,
        capture_output=True,
    )
    (wheel,) = out.glob("binsim_loop-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())

    modules = {
        p.relative_to(ROOT).as_posix()
        for p in PACKAGE_DIR.rglob("*.py")
        if "__pycache__" not in p.parts
    }
    assert modules <= names
    assert set(expected_data_files().values()) <= names
    scripts = [
        n for n in names if n.startswith(("binsim_loop/_hrir_data/", "binsim_loop/_scenarios/"))
    ]
    assert not [n for n in scripts if n.endswith(".py")]
    # nothing but the package and its metadata (no tools/, no tests/)
    assert {n.split("/")[0] for n in names} == {
        "binsim_loop",
        wheel.name.split("-py3")[0] + ".dist-info",
    }
