"""Figures without pyplot: each plot builds its own `matplotlib.figure.Figure` on the Agg canvas.

No global state is touched (no ``matplotlib.use``, no pyplot figure manager), so importing
binsim-loop in a notebook leaves its backend alone, and a figure saved here is written
atomically (`binsim_loop.outputs.replacing`).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["new_axes", "save_figure", "title_text"]

#: Most characters of a name (a scenario's, a file's) in a title: the rest is cut.
TITLE_NAME_CHARS = 32


def title_text(name: str, chars: int = TITLE_NAME_CHARS) -> str:
    """``name`` for a title: one line, cut to ``chars`` characters with an ellipsis."""
    text = " ".join(str(name).split())
    return text if len(text) <= chars else text[: chars - 1] + "…"


def new_axes(figsize: tuple[float, float], ncols: int = 1, nrows: int = 1, **kwargs):
    """Axes of a new figure on the Agg canvas.

    Parameters
    ----------
    figsize : (float, float), inches
    ncols : int
        Panels side by side.
    nrows : int
        Panels one above the other.
    **kwargs
        Passed to `matplotlib.figure.Figure.subplots` (e.g. ``width_ratios``, ``sharex``).

    Returns
    -------
    matplotlib Axes, or an array of them when there are several panels
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(figure)
    return figure.subplots(nrows, ncols, **kwargs)


def save_figure(ax, path: str | Path, dpi: int = 130) -> None:
    """Save the figure of ``ax`` (or a figure) atomically: a temporary name, then a rename."""
    from binsim_loop.outputs import replacing

    figure = getattr(ax, "figure", ax)
    with replacing(path) as tmp:
        figure.savefig(tmp, dpi=dpi, format=Path(path).suffix.lstrip(".") or "png")
