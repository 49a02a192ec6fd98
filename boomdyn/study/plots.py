"""Figures of scenario runs and sweeps (PNG, SVG or PDF), drawn without pyplot.

Every figure is a :class:`matplotlib.figure.Figure` on its own Agg canvas: nothing here selects
or changes matplotlib's backend, so a Jupyter user's ``%matplotlib`` setting is left alone. Every
text taken from a file (titles, case names, axis names) is drawn as plain text
(``parse_math=False``): a ``$`` in a title is a dollar sign, not mathtext. Output bytes are
reproducible: no software version, date or random id goes into the file.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from boomdyn.base.args import PLOT_FORMATS
from boomdyn.base.io import atomic_writer

DPI = 150


#: a channel whose samples are all within this of zero in every case, in the CSV's units (N,
#: deg, m, rad/s, m/s), is identically zero (e.g. fy of a symmetric case: ~1e-10 N of rounding)
ZERO_TOL = 1e-6
_UNITS = (("rad_s", "rad/s"), ("m_s", "m/s"), ("deg", "deg"), ("N", "N"), ("m", "m"), ("s", "s"))
#: event kind -> (marker, legend text)
EVENT_MARKERS = {
    "static_to_moving": ("^", "EB static -> moving (starts sliding)"),
    "moving_to_static": ("v", "EB moving -> static (sticks)"),
    "reversal": ("d", "u6 reverses while sliding"),
    "disconnect": ("X", "disconnect (run ends: envelope left)"),
}
_METADATA = {
    "png": {"Software": None},
    "svg": {"Date": None, "Creator": None},
    "pdf": {"CreationDate": None, "Creator": None, "Producer": None},
}


def new_figure(width_in: float, height_in: float):
    """A Figure on its own Agg canvas (pyplot and the backend untouched)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in))
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path: Path, fmt: str = "png") -> None:
    """Write ``fig`` to ``path`` atomically in ``fmt`` (PLOT_FORMATS) at DPI, reproducibly."""
    data = figure_bytes(fig, fmt)
    with atomic_writer(path, binary=True) as fh:
        fh.write(data)


def figure_bytes(fig, fmt: str = "png") -> bytes:
    """The file of ``fig`` in ``fmt`` (PLOT_FORMATS) at DPI: the same bytes on every run."""
    import io

    import matplotlib
    from matplotlib.layout_engine import PlaceHolderLayoutEngine

    if fmt not in PLOT_FORMATS:
        raise ValueError(f"plot format must be one of {', '.join(PLOT_FORMATS)}, got {fmt!r}")
    if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):
        fig.set_layout_engine(None)  # left by tight_layout: savefig would draw it twice
    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": "boomdyn", "pdf.compression": 6}):
        fig.savefig(buf, format=fmt, dpi=DPI, metadata=_METADATA[fmt])
    return buf.getvalue()


def axis_label(column: str) -> str:
    """``fx_N`` -> ``fx [N]``, ``x_R_m`` -> ``x_R [m]``, ``u1_rad_s`` -> ``u1 [rad/s]``."""
    for suffix, unit in _UNITS:
        if column.endswith("_" + suffix) and len(column) > len(suffix) + 1:
            return f"{column[: -len(suffix) - 1]} [{unit}]"
    return column


def plain_title(text: str, width: int = 110) -> str:
    """A file's title as plain text wrapped to lines of at most ``width`` characters."""
    return "\n".join(textwrap.wrap(" ".join(str(text).split()), width)) or " "


@dataclass(frozen=True)
class CaseCurves:
    """What the scenario figure shows of one case: its samples and marked events."""

    name: str
    t: np.ndarray  #: sample times [s]
    columns: dict  #: plot column -> samples in the CSV's units
    events: tuple  #: (kind, t [s]) of the events in EVENT_MARKERS, in time order


@dataclass(frozen=True)
class FigureData:
    """Everything :func:`draw_scenario` needs: plain text and numpy arrays (picklable without
    the simulator, for :mod:`boomdyn.study.plotworker`)."""

    title: str
    plot: tuple  #: the scenario's plot columns
    cases: tuple  #: CaseCurves, one per case, in the scenario's order


def figure_data(srun) -> FigureData:
    """The :class:`FigureData` of a :class:`~boomdyn.study.runner.ScenarioRun`."""
    from boomdyn.sim.result import column

    plot = tuple(srun.scenario.plot)
    cases = tuple(
        CaseCurves(
            name=run.case.name,
            t=run.result.t,
            columns={c: column(run.result, c) for c in plot},
            events=tuple((e.kind, e.t) for e in run.result.events if e.kind in EVENT_MARKERS),
        )
        for run in srun.runs
    )
    return FigureData(title=srun.scenario.title, plot=plot, cases=cases)


def shown_columns(data: FigureData) -> tuple:
    """(columns to draw, columns left out because they are identically zero in every case)."""
    shown, zero = [], []
    for c in data.plot:
        peak = max(float(np.nanmax(np.abs(case.columns[c]))) for case in data.cases)
        (zero if peak <= ZERO_TOL else shown).append(c)
    return tuple(shown), tuple(zero)


def _draw_case(ax, case: CaseCurves, y, style, color, kinds_seen):
    """One case's curve and its event markers: one marker line per event kind."""
    ax.plot(case.t, y, style, lw=1.2, color=color)
    points: dict = {}
    for kind, t in case.events:
        points.setdefault(kind, ([], []))
        points[kind][0].append(t)
        points[kind][1].append(float(np.interp(t, case.t, y)))
    for kind, (ts, ys) in points.items():
        end = kind == "disconnect"
        ax.plot(
            ts,
            ys,
            EVENT_MARKERS[kind][0],
            ms=8 if end else 5,
            mfc=color if end else "none",
            mec="k" if end else color,
            mew=1.0,
        )
        kinds_seen.add(kind)


def _legend_entries(data: FigureData, kinds_seen, zero):
    """(handles, labels) of the scenario figure's legend: cases, event kinds drawn, zero panels."""
    from matplotlib.lines import Line2D

    styles = ["-", "--", ":", "-."]
    handles = [
        Line2D([], [], ls=styles[k % 4], color=f"C{k % 10}", lw=1.2) for k in range(len(data.cases))
    ]
    labels = [case.name for case in data.cases]
    for kind in EVENT_MARKERS:
        if kind in kinds_seen:
            m, text = EVENT_MARKERS[kind]
            end = kind == "disconnect"
            handles.append(
                Line2D([], [], ls="none", marker=m, mfc="0.5" if end else "none", mec="0.2", ms=6)
            )
            labels.append(text)
    if zero:
        handles.append(Line2D([], [], ls="none"))
        labels.append("zero in every case, not drawn: " + ", ".join(axis_label(c) for c in zero))
    return handles, labels


def bottom_legend(fig, handles, labels, ncol: int, fontsize: float):
    """A legend in plain text centred at the figure's bottom edge, in ``ncol`` columns or fewer
    when that is wider than the figure; returns the Legend (None without entries)."""
    from boomdyn.study.figlayout import PAD_IN

    if not handles:
        return None
    width_in = fig.get_figwidth() - 2.0 * PAD_IN
    for n in range(min(ncol, len(handles)), 0, -1):
        leg = fig.legend(
            handles, labels, loc="lower center", ncol=n, fontsize=fontsize, frameon=False
        )
        for t in leg.get_texts():
            t.set_parse_math(False)
        if n == 1 or legend_width_in(fig, leg) <= width_in:
            break
        leg.remove()
    return leg


def legend_width_in(fig, leg) -> float:
    """Width [in] of a legend as it will be drawn."""
    b = leg.get_window_extent(fig.canvas.get_renderer())
    return b.width / fig.dpi


def plot_scenario(srun, path: Path, fmt: str = "png") -> None:
    """Write :func:`scenario_figure` to ``path`` in ``fmt``."""
    save_figure(scenario_figure(srun), path, fmt)


def scenario_figure(srun):
    """:func:`draw_scenario` of a :class:`~boomdyn.study.runner.ScenarioRun`."""
    return draw_scenario(figure_data(srun))


#: height of one row of panels [in]
PANEL_H_IN = 2.6


def draw_scenario(data: FigureData):
    """The scenario's plot columns against time, one line per case; the EB switching events and
    disconnects marked on each curve and explained in the legend; a channel identically zero in
    every case gets no panel (the legend says so). Margins from the texts' sizes
    (:func:`boomdyn.study.figlayout.grid_layout`). Returns the Figure."""
    from boomdyn.study.figlayout import grid_layout, legend_top_in

    cols, zero = shown_columns(data)
    cols = cols or data.plot[:1]  # all zero: still one panel, to show it
    n = len(cols)
    ncol = 2 if n > 1 else 1
    nrow = math.ceil(n / ncol)
    fig = new_figure(6.0 * ncol, PANEL_H_IN * nrow + 1.0)
    axes = fig.subplots(nrow, ncol, squeeze=False, sharex=True)
    styles = ["-", "--", ":", "-."]
    kinds_seen: set = set()
    for i, c in enumerate(cols):
        ax = axes[i // ncol][i % ncol]
        for k, case in enumerate(data.cases):
            _draw_case(ax, case, case.columns[c], styles[k % 4], f"C{k % 10}", kinds_seen)
        ax.set_ylabel(axis_label(c), parse_math=False)
        ax.grid(alpha=0.3)
    for j in range(n, nrow * ncol):
        axes[j // ncol][j % ncol].axis("off")
        above = axes[j // ncol - 1][j % ncol]  # the lowest drawn panel of that column
        above.xaxis.set_tick_params(labelbottom=True)
        above.set_xlabel("t [s]")
    for ax in axes[-1][: n - (nrow - 1) * ncol]:
        ax.set_xlabel("t [s]")
    leg = bottom_legend(fig, *_legend_entries(data, kinds_seen, zero), ncol=3, fontsize=8)
    leg_top = legend_top_in(fig, leg)
    fig.set_size_inches(6.0 * ncol, PANEL_H_IN * nrow + leg_top + 0.5)
    fig.suptitle(plain_title(data.title), fontsize=10, parse_math=False)
    grid_layout(fig, axes, bottom_in=leg_top)
    return fig
