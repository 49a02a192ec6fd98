"""Figures (issue 12 plot defects, issue 13 class 8): panels, labels, events, formats, backend,
plain-text titles."""

import struct
import subprocess
import sys

import pytest

from boomdyn.analysis.trim import trim
from boomdyn.sim.system import System
from boomdyn.study.plots import axis_label, scenario_figure
from boomdyn.study.runner import run_scenario
from boomdyn.study.scenario import load_scenario, parse_scenario


@pytest.fixture(scope="module")
def system_trim():
    s = System.build()
    return s, trim(s, raise_on_failure=True)


def _scenario(title="t", plot=("fx_N", "fy_N", "fz_N", "x_R_m"), horizon=2.0, cases=None):
    cases = cases or [dict(name="down", displacement_m=[0.0, 0.0, 0.3])]
    d = dict(name="p", title=title, horizon_s=horizon, plot=list(plot), cases=cases)
    return parse_scenario(d, "<test>")


def _drawn(fig):
    return [ax for ax in fig.axes if ax.axison]


def _legend_texts(fig):
    return [t.get_text() for leg in fig.legends for t in leg.get_texts()]


def test_axis_labels():
    assert axis_label("x_R_m") == "x_R [m]"  # was "x [R_m]"
    assert axis_label("fx_N") == "fx [N]"
    assert axis_label("u1_rad_s") == "u1 [rad/s]"
    assert axis_label("u6_m_s") == "u6 [m/s]"
    assert axis_label("theta_t_deg") == "theta_t [deg]"
    assert axis_label("l_m") == "l [m]"


def test_zero_channel_gets_no_panel(system_trim):
    """A vertical disturbance of the symmetric trim: fy is zero (to rounding) in every case, so
    it gets no panel, and the legend says so; x_R is labelled x_R [m]."""
    s, tr = system_trim
    fig = scenario_figure(run_scenario(s, _scenario(), tr))
    labels = [ax.get_ylabel() for ax in _drawn(fig)]
    assert labels == ["fx [N]", "fz [N]", "x_R [m]"]
    assert any("not drawn: fy [N]" in t for t in _legend_texts(fig))


def test_events_and_disconnect_marked(system_trim):
    """fig5a's 1 m case slides and sticks and disconnects: each kind has a legend entry."""
    s, tr = system_trim
    scen = load_scenario("fig5a")
    from dataclasses import replace

    srun = run_scenario(s, replace(scen, cases=scen.cases[2:]), tr)
    texts = " | ".join(_legend_texts(scenario_figure(srun)))
    for want in ("lateral_1.0", "static -> moving", "moving -> static", "disconnect"):
        assert want in texts, texts


def test_math_title_is_plain_text(system_trim, tmp_path):
    """A title with $...$ is drawn as written (no mathtext: '$\\undefined$' would raise)."""
    s, tr = system_trim
    title = r"cost $5 and $\undefinedcommand{x}$ 50 % _x_"
    srun = run_scenario(s, _scenario(title=title, horizon=0.2), tr)
    fig = scenario_figure(srun)
    assert fig._suptitle.get_text() == title
    from boomdyn.study.plots import save_figure

    for fmt in ("png", "svg", "pdf"):
        save_figure(fig, tmp_path / f"f.{fmt}", fmt)  # mathtext would raise here


def test_title_bounded(python_calls):
    """A 1 MB title is refused at validation, at once (before any run or file)."""
    from boomdyn.base.errors import ConfigError

    raised, calls = python_calls(_scenario, title="x" * 1_000_000)
    assert isinstance(raised, ConfigError) and "at most 200" in str(raised)
    assert calls < 5000  # refused by its length, before any per-character work
    _scenario(title="y" * 200)  # the bound itself is fine


def test_library_plot_leaves_backend_alone(tmp_path):
    """A Jupyter user's backend survives a plot (the old code called matplotlib.use("Agg")), and
    pyplot is never imported."""
    code = f"""
import sys, matplotlib
matplotlib.use("pdf")
from boomdyn.sim.system import System
from boomdyn.analysis.trim import trim
from boomdyn.study.runner import run_scenario, write_scenario
from boomdyn.study.scenario import load_scenario
from dataclasses import replace
s = System.build(); tr = trim(s)
sc = load_scenario("fig4")
sr = run_scenario(s, replace(sc, horizon=0.5, cases=sc.cases[:1]), tr)
write_scenario(sr, __import__("pathlib").Path({str(tmp_path)!r}))
assert matplotlib.get_backend() == "pdf", matplotlib.get_backend()
assert "matplotlib.pyplot" not in sys.modules
print("ok")
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0 and p.stdout.strip() == "ok", p.stderr
    assert (tmp_path / "fig4.png").exists()


def _png_size(data):
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


@pytest.mark.parametrize("fmt,magic", [("png", b"\x89PNG"), ("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_run_format_option(tmp_path, fmt, magic):
    """`boomdyn run --format` writes the figure in that format, the same bytes twice; PNG at
    150 dpi (a 12 in wide figure is 1800 px)."""
    out = []
    for k in (1, 2):
        d = tmp_path / f"r{k}"
        subprocess.run(
            [sys.executable, "-m", "boomdyn.cli", "run", "fig4", "--out", str(d), "--format", fmt],
            check=True,
            capture_output=True,
        )
        out.append((d / f"fig4.{fmt}").read_bytes())
    assert out[0] == out[1] and out[0].startswith(magic)
    if fmt == "png":
        assert _png_size(out[0])[0] == 1800


def test_bad_format_refused(tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "boomdyn.cli", "run", "fig4", "--out", str(tmp_path / "o")]
        + ["--format", "gif"],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2 and "--format" in p.stderr and not (tmp_path / "o").exists()


def test_sweep_figure_marks_disconnects_and_rms_window():
    """Disconnected cases are marked and explained; the title says over which time the RMS is."""
    from boomdyn.study.sweep import parse_sweep, sweep_figure

    sw = parse_sweep(
        dict(name="s", title="t", horizon_s=20.0, grid=dict(displacement_y_m=[0.1, 1.0])), "<t>"
    )
    rows = [
        dict(
            status=st,
            t_end_s=te,
            **{f"{k}_f{c}_N": 1.0 for k in ("peak_abs", "rms") for c in "xyz"},
        )
        for st, te in (("completed", 20.0), ("disconnect", 11.2))
    ]
    fig = sweep_figure(sw, rows)
    assert "t = 0 to 20 s (or to its disconnect)" in fig._suptitle.get_text()
    assert any("disconnect before the horizon" in t for t in _legend_texts(fig))
    _assert_laid_out(fig)


def test_report_title_is_plain_markdown():
    """A scenario title in the report is plain text: Markdown/math markup escaped."""
    from boomdyn.study.paper import plain_md

    assert plain_md(r"$x$ *a* _b_ <i> a|b \ ok") == r"\$x\$ \*a\* \_b\_ \<i\> a\|b \\ ok"


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def _assert_laid_out(fig):
    """Drawn at the files' DPI: every panel's texts (tick labels, offset text, axis labels),
    the legend and the title inside the figure and clear of each other."""
    from boomdyn.study.plots import DPI

    fig.set_dpi(DPI)
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    named = [(f"panel {ax.get_ylabel()}", ax.get_tightbbox(r)) for ax in _drawn(fig)]
    named += [("legend", leg.get_window_extent(r)) for leg in fig.legends]
    if fig._suptitle is not None:
        named.append(("title", fig._suptitle.get_window_extent(r)))
    W, H = fig.bbox.width, fig.bbox.height
    for name, b in named:
        assert b.x0 >= 0 and b.y0 >= 0 and b.x1 <= W and b.y1 <= H, (name, b, W, H)
    for i, (n1, b1) in enumerate(named):
        for n2, b2 in named[i + 1 :]:
            assert not _overlap(b1, b2), (n1, b1, n2, b2)


@pytest.mark.parametrize(
    "plot,ncases,title",
    [
        (("fx_N", "fy_N", "fz_N", "phi_deg"), 3, "fig5a-like"),
        (("fx_N", "fz_N", "l_m"), 12, "odd panel count and twelve cases " * 6),  # 2-line title
        (("fz_N",), 5, "one panel, 6 in wide: the legend takes fewer columns"),
        (("theta_deg", "fx_N"), 2, "theta varies by ~1e-4 deg: offset text above the axis"),
    ],
)
def test_layout_texts_clear(system_trim, plot, ncases, title):
    """The computed margins (figlayout.grid_layout, no tight_layout) leave no text clipped or
    overlapping, for long titles, many cases, an empty grid cell and offset texts."""
    s, tr = system_trim
    if "offset" in title:
        cases = [dict(name=f"c{k}", displacement_m=[0.0, 0.0, 1e-6 * (k + 1)]) for k in range(2)]
    else:
        cases = [
            dict(name=f"case_{k}", displacement_m=[0.0, 0.02 * (k + 1), 0.3]) for k in range(ncases)
        ]
    srun = run_scenario(s, _scenario(title=title, plot=plot, horizon=0.5, cases=cases), tr)
    fig = scenario_figure(srun)
    _assert_laid_out(fig)
    if "offset" in title:
        assert any(ax.yaxis.get_offset_text().get_text() for ax in _drawn(fig))
