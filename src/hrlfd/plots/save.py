"""Writing a figure to a PNG file without pyplot."""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["save_figure"]


def save_figure(fig: Figure, out_path: str | Path) -> Path:
    """Render ``fig`` on an Agg canvas and write it to ``out_path`` as PNG (parent directories created).

    Returns the written path.
    """
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(out_path, format="png")
    return out_path
