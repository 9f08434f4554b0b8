"""Matplotlib figures of results, headless (Agg).

The only module of :mod:`mbsim.post` that imports matplotlib; the analysis modules stay
free of it. Figures have a fixed size in pixels (see :data:`SIZES`) so a paper or a slide
gets what it expects; the format follows the output's extension.
"""
from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

# name -> (width in, height in, dpi)
SIZES = {
    "paper": (6.0, 4.5, 150),  # 900 x 675 px: a single-column figure
    "slide": (10.0, 5.625, 100),  # 1000 x 562 px: 16:9
    "square": (5.5, 5.5, 150),  # 825 x 825 px: maps and animations
}
FORMATS = (".png", ".svg", ".pdf")
COLOURS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def pixel_size(size: str) -> tuple[int, int]:
    """(width, height) in pixels of a figure of ``size`` saved as PNG."""
    w, h, dpi = SIZES[size]
    return int(round(w * dpi)), int(round(h * dpi))


def new_figure(size: str = "paper", rows: int = 1):
    """A figure of one of :data:`SIZES` and its axes (an array of them for ``rows`` > 1,
    sharing the x axis)."""
    w, h, dpi = SIZES[size]
    fig, ax = plt.subplots(rows, 1, figsize=(w, h), dpi=dpi, layout="constrained",
                           sharex=True, squeeze=rows == 1)
    return fig, ax if rows == 1 else ax[:, 0]


def movie_figure(inches: float, dpi: int):
    """A square figure for an animation, with fixed margins: a layout engine would redo
    its work on every frame."""
    fig = plt.figure(figsize=(inches, inches), dpi=dpi)
    ax = fig.add_axes((0.15, 0.11, 0.8, 0.8))
    return fig, ax


def colour(i: int) -> str:
    return COLOURS[i % len(COLOURS)]


def finish(fig, ax, title: str, note: str = "", legend: bool = False) -> None:
    """Title, an optional note under the axes (small type), a legend when asked."""
    ax.set_title(title, fontsize="medium")
    if note:
        fig.get_layout_engine().set(h_pad=0.08)
        fig.supxlabel(note, fontsize="x-small", color="0.3")
    if legend:
        ax.legend(fontsize="small", markerscale=2, loc="best", framealpha=0.85)
    ax.grid(True, lw=0.4, alpha=0.5)


PNG_COLOURS = 256  # a palette PNG: a third of the size of RGBA for plots, no visible loss


def save(fig, path: str) -> None:
    """Write the figure; the format follows the extension (PNG, SVG or PDF)."""
    ext = os.path.splitext(path)[1].lower()
    if ext == ".png":
        import io

        from PIL import Image

        buffer = io.BytesIO()
        fig.savefig(buffer, dpi=fig.dpi, format="png")
        buffer.seek(0)
        with Image.open(buffer) as im:
            im.convert("RGB").quantize(PNG_COLOURS).save(path, optimize=True)
    else:
        fig.savefig(path, dpi=fig.dpi, format=ext[1:] if ext in FORMATS else None)
    plt.close(fig)


def axis_label(quantity: str, units: str) -> str:
    """``quantity (units)``; units ``1`` or empty are left out."""
    return f"{quantity} ({units})" if units and units != "1" else quantity


def wrapped(degrees: bool) -> str:
    """The wrapping interval, in the units shown."""
    return "wrapped to [−180°, 180°)" if degrees else "wrapped to [−π, π)"


def angle_units(degrees: bool) -> tuple[float, str, str]:
    """(scale from rad, angle units, rate units)."""
    import numpy as np

    return (180.0 / np.pi, "deg", "deg/s") if degrees else (1.0, "rad", "rad/s")


def record_map(x, y, values, *, xlabel: str, ylabel: str, label: str, title: str,
               note: str = "", log: bool = False, size: str = "square", scatter=False):
    """A record over two axes: a grid as cells (``values`` (len(y), len(x))), random or
    listed members as points coloured by value. Members without a value (NaN: a flip
    record's never flipped, a failed member) are left white. Returns the figure."""
    import numpy as np
    from matplotlib import colors

    fig, ax = new_figure(size)
    finite = values[np.isfinite(values)]
    positive = finite[finite > 0]
    norm = None
    if log and positive.size:  # from the 1st percentile: a few near-zero values (a start
        # on the edge of a flip) would squash the rest into one colour
        norm = colors.LogNorm(vmin=np.percentile(positive, 1), vmax=positive.max(),
                              clip=False)
    cmap = plt.get_cmap("viridis").with_extremes(bad="white")
    masked = np.ma.masked_invalid(values)
    if scatter:
        art = ax.scatter(x, y, c=masked, s=6, cmap=cmap, norm=norm, linewidths=0)
    else:
        art = ax.pcolormesh(x, y, masked, cmap=cmap, norm=norm, shading="nearest")
    fig.colorbar(art, ax=ax, label=label, shrink=0.85, extend="min" if norm else "neither")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize="medium")
    if note:
        fig.supxlabel(note, fontsize="x-small", color="0.3")
    return fig
