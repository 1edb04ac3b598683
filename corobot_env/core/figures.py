"""Figures for files: a matplotlib ``Figure`` on its own Agg canvas, never through pyplot.

Every PNG the package writes (fusion, terrain, bench, demo, training curve) starts here. The
figure is not registered with pyplot and the process-wide backend is left alone, so writing a
figure neither switches a notebook's backend nor closes an interactive window, and nothing has
to be closed afterwards. matplotlib is the ``viz`` extra; without it the caller's error type
says what to install.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["VIZ_HINT", "new_figure"]

#: How to get matplotlib, for error messages.
VIZ_HINT = "pip install 'corobot-env[viz]' (the viz extra)"


def new_figure(error: type[Exception], what: str = "figures", **options: Any) -> Figure:
    """A ``Figure(**options)`` (``figsize``, ``constrained_layout``, …) with an Agg canvas.

    Raises:
        error: matplotlib is not installed (the message names ``what`` needs it).
    """
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise error(f"{what} need matplotlib: {VIZ_HINT}") from exc
    fig = Figure(**options)
    FigureCanvasAgg(fig)
    return fig
