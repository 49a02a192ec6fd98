"""Subplot margins from the texts a figure will show, measured without drawing it.

``Figure.tight_layout`` finds the margins by laying out every tick of every axes (a draw
without pixels) before the real draw: about as costly as the draw itself. The texts that decide
the margins are known before any draw, though: the tick labels are the axis formatter's strings
at the locator's ticks, the axis labels, the title and the legend are Text artists. This module
measures those strings with the canvas's renderer (font metrics only, no rasterizing) and sets
the grid's margins and gaps in inches, :data:`PAD_IN` between neighbouring texts and at the
figure's edge.
"""

from __future__ import annotations

import math

#: space between neighbouring texts and between a text and the figure's edge [in] (as
#: tight_layout's default pad: 1.08 font sizes of 10 pt)
PAD_IN = 0.15


class _Meter:
    """Text sizes in inches on the figure's Agg renderer (metrics only, nothing rasterized)."""

    def __init__(self, fig):
        self.renderer = fig.canvas.get_renderer()
        self.dpi = fig.dpi
        self.width_in, self.height_in = fig.get_figwidth(), fig.get_figheight()
        self._cache: dict = {}

    def text(self, s: str, size) -> tuple:
        """(width, height) [in] of one line ``s`` at font size ``size`` (points or a name)."""
        from matplotlib.font_manager import FontProperties

        key = (s, size)
        if key not in self._cache:
            prop = FontProperties(size=size)
            w, h, _ = self.renderer.get_text_width_height_descent(s, prop, ismath=False)
            _, lp_h, _ = self.renderer.get_text_width_height_descent("lp", prop, ismath=False)
            self._cache[key] = (w / self.dpi, max(h, lp_h) / self.dpi)
        return self._cache[key]

    def artist(self, a) -> tuple:
        """(x0, y0, x1, y1) [in from the figure's lower left corner] of a drawn-to-be artist."""
        b = a.get_window_extent(self.renderer)
        return b.x0 / self.dpi, b.y0 / self.dpi, b.x1 / self.dpi, b.y1 / self.dpi


def tick_labels(axis) -> tuple:
    """(ticks inside the view as (position in the view 0..1, label), offset text) of a linear
    ``axis`` as it will draw them: the formatter's strings at the locator's ticks, as
    ``Axis._update_ticks`` makes them (the locator's tick count follows the axes' current size)."""
    locs = list(axis.get_major_locator()())
    labels = axis.get_major_formatter().format_ticks(locs)
    lo, hi = sorted(axis.get_view_interval())
    span = hi - lo
    tol = span * 1e-10
    shown = [
        ((v - lo) / span if span > 0 else 0.5, s)
        for v, s in zip(locs, labels, strict=True)
        if lo - tol <= v <= hi + tol and s
    ]
    return shown, axis.get_major_formatter().get_offset()


def _tick_out_in(which: str) -> float:
    """How far a tick label's near edge is from the spine: tick length + pad [in]."""
    import matplotlib

    rc = matplotlib.rcParams
    return (rc[f"{which}.major.size"] + rc[f"{which}.major.pad"]) / 72.0


def _overhang(ticks, sizes, length_in: float) -> tuple:
    """How far labels centred on ticks at view positions 0..1 of an axis ``length_in`` [in]
    long reach beyond its (low, high) end [in]; ``sizes``: their extents along the axis."""
    low = max((s / 2.0 - f * length_in for (f, _), s in zip(ticks, sizes, strict=True)), default=0)
    high = max(
        (s / 2.0 - (1.0 - f) * length_in for (f, _), s in zip(ticks, sizes, strict=True)),
        default=0.0,
    )
    return max(low, 0.0), max(high, 0.0)


def axes_extents(ax, meter: _Meter) -> tuple:
    """How far the texts of ``ax`` reach beyond its frame, (left, right, bottom, top) [in]:
    y tick labels and y label on the left, x tick labels and x label below, the offset texts
    ("1e6", "+3.3e1") above the y axis and below the x axis, and tick labels at an axis's end
    reaching past it."""
    import matplotlib

    rc = matplotlib.rcParams
    pos = ax.get_position()
    ax_w, ax_h = pos.width * meter.width_in, pos.height * meter.height_in
    left = right = bottom = top = 0.0
    y_ticks, y_offset = tick_labels(ax.yaxis)
    if ax.yaxis.get_tick_params().get("labelleft", True) and y_ticks:
        sizes = [meter.text(s, rc["ytick.labelsize"]) for _, s in y_ticks]
        left = _tick_out_in("ytick") + max(w for w, _ in sizes)
        bottom, top = _overhang(y_ticks, [h for _, h in sizes], ax_h)
    if ax.get_ylabel():
        x0, _, x1, _ = meter.artist(ax.yaxis.label)
        left += ax.yaxis.labelpad / 72.0 + (x1 - x0)
    if y_offset:
        offset_h = meter.text(y_offset, rc["ytick.labelsize"])[1]
        top = max(top, ax.yaxis.OFFSETTEXTPAD / 72.0 + offset_h)
    x_ticks, x_offset = tick_labels(ax.xaxis)
    if ax.xaxis.get_tick_params().get("labelbottom", True) and x_ticks:
        sizes = [meter.text(s, rc["xtick.labelsize"]) for _, s in x_ticks]
        low, right = _overhang(x_ticks, [w for w, _ in sizes], ax_w)
        left = max(left, low)
        below = 0.0
        if ax.get_xlabel():
            _, y0, _, y1 = meter.artist(ax.xaxis.label)
            below = ax.xaxis.labelpad / 72.0 + (y1 - y0)
        if x_offset:
            offset_h = meter.text(x_offset, rc["xtick.labelsize"])[1]
            below = max(below, ax.xaxis.OFFSETTEXTPAD / 72.0 + offset_h)
        bottom = max(bottom, _tick_out_in("xtick") + max(h for _, h in sizes) + below)
    return left, right, bottom, top


def grid_layout(fig, axes, bottom_in: float = 0.0) -> None:
    """Set the margins and gaps of the subplot grid ``axes`` (rows of Axes; axes switched off
    are skipped) so that every text clears its neighbours, the title and the figure's edge by
    :data:`PAD_IN`; the grid stays above ``bottom_in`` [in] (a legend below it). Twice: the
    ticks a locator picks depend on the axes' size, which the first pass sets."""
    for _ in range(2):
        fig.subplots_adjust(**_grid_params(fig, axes, bottom_in))


def _grid_params(fig, axes, bottom_in: float) -> dict:
    """``subplots_adjust`` arguments for :func:`grid_layout` at the axes' current sizes."""
    meter = _Meter(fig)
    W, H = meter.width_in, meter.height_in
    nrow, ncol = len(axes), len(axes[0])
    ext = [[axes_extents(ax, meter) if ax.axison else (0.0,) * 4 for ax in row] for row in axes]
    col_left = [max(ext[i][j][0] for i in range(nrow)) for j in range(ncol)]
    col_right = [max(ext[i][j][1] for i in range(nrow)) for j in range(ncol)]
    row_bottom = [max(e[2] for e in ext[i]) for i in range(nrow)]
    row_top = [max(e[3] for e in ext[i]) for i in range(nrow)]
    top_in = 0.0
    if fig._suptitle is not None and fig._suptitle.get_text():
        top_in = H - meter.artist(fig._suptitle)[1]
    left = PAD_IN + col_left[0]
    right = PAD_IN + col_right[-1]
    top = top_in + PAD_IN + row_top[0]
    bottom = bottom_in + PAD_IN + row_bottom[-1]
    wgap = max((col_right[j] + PAD_IN + col_left[j + 1] for j in range(ncol - 1)), default=0.0)
    hgap = max((row_bottom[i] + PAD_IN + row_top[i + 1] for i in range(nrow - 1)), default=0.0)
    ax_w = (W - left - right - (ncol - 1) * wgap) / ncol
    ax_h = (H - top - bottom - (nrow - 1) * hgap) / nrow
    if not (ax_w > 0.0 and ax_h > 0.0 and math.isfinite(ax_w + ax_h)):
        raise ValueError(f"no room for a {nrow} x {ncol} grid of axes in {W:g} x {H:g} in")
    return dict(
        left=left / W,
        right=1.0 - right / W,
        bottom=bottom / H,
        top=1.0 - top / H,
        wspace=wgap / ax_w,
        hspace=hgap / ax_h,
    )


def legend_top_in(fig, legend) -> float:
    """Height [in] above the figure's bottom edge of the top of ``legend`` (0 without one)."""
    if legend is None:
        return 0.0
    return _Meter(fig).artist(legend)[3]
