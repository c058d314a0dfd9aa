"""Matplotlib figures of the batches: a figure on its own canvas, and success-rate bars.

This is the only module of the project that imports matplotlib (the Agg backend, on figures of
its own: pyplot's global state is never touched); :mod:`jarvis_mj.batch.report` and
:mod:`jarvis_mj.batch.benchmark` draw on the figures it makes. Plotting functions return the
:class:`matplotlib.figure.Figure` so callers and tests can inspect or save it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from jarvis_mj.batch.stats import SuccessSummary
from jarvis_mj.errors import JarvisError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["figure_width", "new_figure", "require_matplotlib", "success_bars"]


def require_matplotlib() -> None:
    """Raise :class:`JarvisError` with the install hint when matplotlib is missing."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:  # pragma: no cover - matplotlib is in the dev extra
        raise JarvisError(
            "reports need matplotlib: pip install matplotlib (or pip install -e '.[dev]')"
        ) from None


def new_figure(width: float, height: float) -> Figure:
    """A new figure on its own Agg canvas (no pyplot, no global backend switch) [inches]."""
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def figure_width(n: int) -> float:
    """The width of a figure with ``n`` bars, boxes or groups [inches]."""
    return max(4.5, 1.2 + 1.1 * n)


def success_bars(
    summaries: Sequence[SuccessSummary],
    labels: Sequence[str],
    colors: str | Sequence[str],
    title: str,
) -> Figure:
    """One bar per summary: its success rate [%] with the 95% Wilson interval as error bars,
    under its label (one per summary) and in its colour (one, or one per summary)."""
    fig = new_figure(figure_width(len(summaries)), 3.8)
    ax = fig.add_subplot()
    x = list(range(len(summaries)))
    rates = [100 * s.rate for s in summaries]
    lo = [100 * (s.rate - s.ci95[0]) for s in summaries]
    hi = [100 * (s.ci95[1] - s.rate) for s in summaries]
    ax.bar(x, rates, yerr=[lo, hi], capsize=6, color=colors, ecolor="black")
    ax.set_xticks(x, labels, rotation=20, ha="right")
    ax.set_ylim(0, 105)
    ax.set_ylabel("success rate [%]")
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    return fig
