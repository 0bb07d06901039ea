"""The key reference: every scenario key with its default, unit, bounds and meaning."""

from __future__ import annotations

import dataclasses

from binsim_loop.scenario.schema import (
    SECTIONS,
    TOP_LEVEL,
    SourceConfig,
    SourcesEntry,
    TrackingConfig,
    plain_value,
)
from binsim_loop.scenario.validators import toml_text


def reference_markdown() -> str:
    """Every scenario key with its default, unit and meaning, as a Markdown table."""
    lines = ["| key | default | unit | allowed | meaning |", "|---|---|---|---|---|"]
    for key, (doc, default, check, unit) in TOP_LEVEL.items():
        text = "—" if default is None else f"`{toml_text(default, 6)}`"
        lines.append(f"| `{key}` | {text} | {unit} | {check.allowed} | {doc} |")
    for name, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            default = plain_value(f.default)
            text = "—" if default is None else f"`{toml_text(default, 6)}`"
            unit, allowed = f.metadata["unit"], f.metadata["check"].allowed
            lines.append(
                f"| `{name}.{f.name}` | {text} | {unit} | {allowed} | {f.metadata['doc']} |"
            )
    own = {f.name for f in dataclasses.fields(SourceConfig)}
    extra = [("sources[]", f) for f in dataclasses.fields(SourcesEntry) if f.name not in own]
    extra += [("tracking", f) for f in dataclasses.fields(TrackingConfig)]
    for name, f in extra:
        default = plain_value(f.default)
        text = "—" if default is None else f"`{default}`"
        unit, allowed = f.metadata["unit"], f.metadata["check"].allowed
        lines.append(f"| `{name}.{f.name}` | {text} | {unit} | {allowed} | {f.metadata['doc']} |")
    return "\n".join(lines)
