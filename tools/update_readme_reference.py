"""Rewrite the scenario-key table of docs/scenario-keys.md from `reference_markdown`.

Run after adding or changing a scenario key: ``python tools/update_readme_reference.py``
(a test fails while the table is stale).
"""

from pathlib import Path

from binsim_loop.scenario import reference_markdown

README = Path(__file__).resolve().parents[1] / "docs" / "scenario-keys.md"
HEADER = "| key | default | unit |"

text = README.read_text()
start = text.index(HEADER)
end = text.find("\n\n", start)
end = len(text) if end < 0 else end
README.write_text(text[:start] + reference_markdown() + text[end:])
print(f"updated {README}")
