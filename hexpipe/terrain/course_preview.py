"""preview.png of a course: the shaded heightmap with every segment's extent, label and
transition band marked, and the vegetation drag along x beneath it (matplotlib, no GL)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

SEGMENT_COLORS = {"flat": "#7f8c8d", "low-grass": "#7cb342", "rocky": "#8d6e63",
                  "tall-grass": "#2e7d32"}


def segment_color(label: str, k: int = 0) -> str:
    """A stable colour per terrain label (unknown labels: the tab10 cycle)."""
    if label in SEGMENT_COLORS:
        return SEGMENT_COLORS[label]
    from matplotlib import colormaps

    r, g, b, _ = colormaps["tab10"](k % 10)
    return f"#{int(r * 255):02x}{int(g * 255):02x}{int(b * 255):02x}"


def course_preview_png(height_map, lay, cfg, out_png: Path) -> None:
    from matplotlib import colormaps
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import LightSource, Normalize
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    heights = height_map.heights_m
    x0, x1, y0, y1 = height_map.extent_m
    fig = Figure(figsize=(12.0, 6.0), dpi=100)
    FigureCanvasAgg(fig)
    ax, axd = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    low = float(heights.min())
    norm = Normalize(low, low + max(float(np.ptp(heights)), 1e-3))
    cell = min(height_map.dx_m, height_map.dy_m)
    shaded = LightSource(azdeg=315, altdeg=40).shade(heights, cmap=colormaps["gist_earth"],
                                                      norm=norm, blend_mode="soft",
                                                      vert_exag=1.0, dx=cell, dy=cell)
    ax.imshow(shaded, origin="lower", extent=(x0, x1, y0, y1), interpolation="nearest",
              aspect="auto")
    for k, label in enumerate(lay.labels):
        b, e = lay.begin_m[k], lay.end_m[k]
        color = segment_color(label, k)
        ax.axvspan(b, e, ymin=0.93, ymax=1.0, color=color, alpha=0.9)
        ax.text((b + e) / 2, y1 - 0.03 * (y1 - y0), f"{k}: {label}", ha="center", va="top",
                color="w", fontsize=9, fontweight="bold")
        axd.axvspan(b, e, color=color, alpha=0.25)
        if k > 0:
            for a in (ax, axd):
                a.axvline(b, color="w" if a is ax else "k", lw=1.2, ls="--")
            if lay.transition_m > 0:
                ax.axvspan(b - lay.transition_m / 2, b + lay.transition_m / 2, color="w",
                           alpha=0.15)
    ax.add_patch(Circle((0, 0), 0.45, fill=False, color="w", lw=1, ls="--"))
    ax.plot([0], [0], marker="^", color="r", ms=8)
    ax.set_ylabel("y [m]")
    ax.set_title(f"course {','.join(cfg.sequence)} (segment {cfg.segment_m:g} m, transition "
                 f"{cfg.transition_m:g} m, seed {cfg.seed}); heights "
                 f"{low:.3f}..{low + float(np.ptp(heights)):.3f} m")
    xs = np.linspace(x0, x1, 600)
    axd.plot(xs, lay.drag_at(xs), color="k")
    axd.set_ylabel("drag [Pa s]")
    axd.set_xlabel("x [m] (forward; boundaries dashed)")
    axd.set_xlim(x0, x1)
    fig.tight_layout()
    fig.savefig(out_png, metadata={"Software": None})
