"""Figure helpers for every module that draws, and the one module that imports matplotlib (the optional ``plot``
extra): imported only when a figure is made, each figure on its own Agg canvas (no pyplot state, no display),
saved atomically.

Layer: just below :mod:`spallsim.models`, whose evaluation, realism and timing-study reports draw; it needs only the
atomic writer (README, "Layout").
"""

from __future__ import annotations

from pathlib import Path

from spallsim.datasets import atomic_output

PLOT_HINT = "pip install spallsim[plot]"


class PlotExtraMissing(ImportError):
    """matplotlib, the optional ``plot`` extra, is not installed."""


def check_plotting() -> None:
    """Raise :class:`PlotExtraMissing` (one line, with the install hint) unless matplotlib imports."""
    _agg()


def _agg():
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise PlotExtraMissing(f"matplotlib is not installed; {PLOT_HINT}") from None
    return Figure, FigureCanvasAgg


def new_figure(**kwargs):
    """A matplotlib Figure on its own Agg canvas."""
    figure_cls, canvas_cls = _agg()
    fig = figure_cls(layout="constrained", **kwargs)
    canvas_cls(fig)
    return fig


def null_formatter():
    """matplotlib's ``NullFormatter``: no labels on the ticks it formats (an axis whose labelled ticks are set)."""
    _agg()
    from matplotlib.ticker import NullFormatter

    return NullFormatter()


def save_figure(fig, path) -> None:
    """``fig`` as a PNG at ``path``, written atomically."""
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=130)


def check_out_dir(out_dir) -> Path:
    """Refuse an output folder that cannot be created or used, before any work starts.

    Parameters
    ----------
    out_dir : str or os.PathLike
        An existing folder, or a new one whose parent exists.

    Returns
    -------
    pathlib.Path
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out={str(out)!r} exists and is not a folder")
    if not out.exists() and not out.parent.is_dir():
        raise ValueError(f"out={str(out)!r}: its parent folder {str(out.parent)!r} does not exist")
    return out
