"""Matplotlib for the generated figures: the headless pyplot and how a figure is titled,
laid out and saved, shared by every module that writes figures/*.png (figures,
search_figures, tuners)."""

from __future__ import annotations

from pathlib import Path


def pyplot():
    """matplotlib.pyplot on the Agg backend (no screen needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, plt, path: Path, title: str, dpi: int = 110, title_size=None) -> Path:
    """Give `fig` its title and a tight layout (unless it was made with
    layout="constrained", which lays itself out), write it to `path` and close it."""
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    fig.suptitle(title, **({} if title_size is None else {"fontsize": title_size}))
    if not isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine):
        fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
