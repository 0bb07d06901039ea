"""The numbers the docs quote agree with what the code gives (``tools/update_results.py``).

The quick sections (the single-run examples, Fig. 2's four runs) are re-run here; the long
ones (Fig. 3's 6000 runs, the sweeps and room batches) only by the tool. When this fails,
the code changed what the docs say: run ``python tools/update_results.py SECTION`` and read
the diff.
"""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def load_tool():
    """``tools/update_results.py`` as a module."""
    spec = importlib.util.spec_from_file_location(
        "update_results", ROOT / "tools/update_results.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules["update_results"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


TOOL = load_tool()


def test_every_section_has_its_passage_in_the_docs():
    for name in TOOL.SECTIONS:
        assert TOOL.quoted(name), f"no <!-- results: {name} --> passage in the docs"


def test_a_passage_is_rewritten_between_its_markers_only(tmp_path):
    doc = tmp_path / "a.md"
    doc.write_text("before <!-- results: x -->old<!-- /results: x --> after\n")
    assert TOOL.rewrite("x", "new", [doc]) == [doc]
    assert doc.read_text() == "before <!-- results: x -->new<!-- /results: x --> after\n"
    assert TOOL.quoted("x", [doc]) == [(doc, "new")]
    assert TOOL.num(-0.004, 2) == "0.00" and TOOL.num(-1.5, 1) == "−1.5"


@pytest.mark.slow
def test_the_quick_sections_agree_with_the_docs(tmp_path):
    names = [name for name, section in TOOL.SECTIONS.items() if section.quick]
    assert {"run", "fig2"} <= set(names)
    generated = TOOL.generate(names, tmp_path, say=lambda text: None)
    for name, text in generated.items():
        for path, quoted in TOOL.quoted(name):
            assert quoted == text, (
                f"{path.name}, section {name}: the docs say\n{quoted}\nthe code gives\n{text}\n"
                f"(python tools/update_results.py {name} rewrites it)"
            )


README = (ROOT / "README.md").read_text(encoding="utf-8")


def test_the_readme_names_every_output_file_and_shipped_scenario():
    from binsim_loop.outputs import MARKER, OUTPUTS

    section = README[README.index("## Output files") :]
    section = section[: section.index("\n## ", 4)]
    for command, names in OUTPUTS.items():
        row = next(line for line in section.splitlines() if line.startswith(f"| `{command}` |"))
        for name in names:
            stem, suffix = name.rsplit(".", 1) if "." in name else (name, "")
            assert f"`{name}`" in row or f"`{name}/`" in row or f"`{stem}.png`/`.{suffix}`" in row
    assert f"`{MARKER}`" in section and "`compare.json`" in section and "`sweep.json`" in section
    shipped = README[README.index("Shipped: ") :].split("\n\n")[0]
    for path in (ROOT / "scenarios").glob("*.toml"):
        assert f"`{path.name}`" in shipped, path.name


def test_the_readme_contents_link_to_its_headings():
    import re

    def anchor(heading: str) -> str:  # GitHub's: lower case, punctuation dropped, - for spaces
        return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")

    headings = {anchor(h) for h in re.findall(r"^#+ (.+)$", README, flags=re.M)}
    links = re.findall(r"\]\(#([^)]+)\)", README)
    assert len(links) >= 10 and set(links) <= headings, set(links) - headings
    assert "PyAV" in README[: README.index("python -m pytest tests")]
