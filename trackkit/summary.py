"""``summary.png``: top view of every throw's measured and simulated path with its Monte Carlo
landing area (like the study's Fig. 6), drawn with matplotlib's Agg backend."""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from trackkit.io import atomic_path

logger = logging.getLogger(__name__)

__all__ = ["write_summary"]

_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf", "#bcbd22")


def _finite(row: Any, key: str) -> bool:
    """Whether ``row[key]`` is a finite number (missing, None, NaN or text: False)."""
    try:
        return math.isfinite(float(row[key]))
    except (KeyError, TypeError, ValueError):
        return False


def write_summary(path: str | Path, results: Sequence[Any], *, session: Any = None, dpi: int = 150) -> Path:
    """Draw the session's throws from above and save the figure atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Output PNG.
    results : sequence of trackkit.pipeline.ThrowResult
        Each with ``measured`` (t, x, y), ``simulated`` (t, x, y, z, ...), ``landing`` (L, 2),
        ``landing_area`` (P, 2) (any may be None), ``comparison_row`` and ``status``.
    session : trackkit.session.Session, optional
        For the title and the wind arrow.
    dpi : int

    Returns
    -------
    pathlib.Path
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.figure import Figure

    figure = Figure(figsize=(10, 6.5), layout="constrained")
    axes = figure.add_subplot()
    extent = [np.array([0.0, 0.0])]
    for i, result in enumerate(results):
        colour = _COLOURS[i % len(_COLOURS)]
        label = f"throw {result.throw}"
        area = result.landing_area
        if area is not None and len(area) >= 3:
            axes.fill(area[:, 0], area[:, 1], color=colour, alpha=0.18, lw=0)
            axes.plot(area[:, 0], area[:, 1], color=colour, lw=0.8, alpha=0.6)
            extent.append(area)
        if result.landing is not None and len(result.landing):
            axes.scatter(result.landing[:, 0], result.landing[:, 1], s=2, color=colour, alpha=0.25, lw=0)
        sim = result.simulated
        if sim is not None and len(sim):
            xy = sim[["x", "y"]].to_numpy()
            axes.plot(xy[:, 0], xy[:, 1], "--", color=colour, lw=1.6, label=f"{label} simulated")
            axes.plot(*xy[-1], marker="x", color=colour, ms=8, mew=2)
            extent.append(xy)
        measured = result.measured
        if measured is not None and len(measured):
            xy = measured[["x", "y"]].dropna().to_numpy()
            if len(xy):
                # a path whose landing was not measured (the drone lost the disc, or it left the
                # picture) ends in a hollow marker: its last point is not a landing
                landed = _finite(getattr(result, "comparison_row", None) or {}, "measured_landing_x")
                axes.plot(xy[:, 0], xy[:, 1], "-", color=colour, lw=2.0,
                          label=f"{label} measured" + ("" if landed else " (landing not seen)"))
                axes.plot(*xy[-1], marker="o", color=colour, ms=6, mfc=colour if landed else "white", mew=1.5)
                extent.append(xy)
        if (sim is None or not len(sim)) and (measured is None or not len(measured)):
            axes.plot([], [], " ", label=f"{label}: {result.status} ({(result.message or '')[:60]})")
    axes.plot(0, 0, marker="^", color="k", ms=8, label="release point")
    points = np.vstack(extent)
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = max(hi[0] - lo[0], hi[1] - lo[1], 10.0)
    pad = 0.06 * span
    axes.set_xlim(lo[0] - pad, hi[0] + pad)
    axes.set_ylim(lo[1] - pad, hi[1] + pad)
    axes.set_aspect("equal", adjustable="box")
    axes.grid(True, alpha=0.3)
    axes.set_xlabel("x downrange (m)")
    axes.set_ylabel("y left (m)")
    title = "measured (solid) and simulated (dashed) paths, Monte Carlo landing areas"
    if session is not None:
        wind = session.wind
        title = f"{session.name}: {title}\nwind {wind.speed:.1f} m/s toward {math.degrees(wind.direction):.0f} deg"
        if wind.speed > 0:
            x0, y0 = lo[0] + 0.08 * span, hi[1] - 0.02 * span
            length = 0.08 * span
            axes.annotate("", xy=(x0 + length * math.cos(wind.direction), y0 + length * math.sin(wind.direction)),
                          xytext=(x0, y0), arrowprops={"arrowstyle": "->", "color": "0.3", "lw": 1.5})
            axes.text(x0, y0 - 0.03 * span, "wind", color="0.3", fontsize=8)
    axes.set_title(title, fontsize=10)
    axes.legend(fontsize=7, loc="best", ncols=2 if len(results) > 3 else 1)
    path = Path(path)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, dpi=dpi, format="png")
    return path
