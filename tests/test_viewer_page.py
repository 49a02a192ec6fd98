"""``boomdyn view``: the HTML page without a server, its title and on-screen values, the load
arrow outside the fuselage (issue 12), and every number of the viewer's input checked (issue 13,
class 11: ``t_s = 1e20`` was a msgpack traceback, ``--speed 1e-310`` an overflow, ``--hold nan``
accepted).

The browser checks use headless Chromium like tests/test_viewer.py (``.ci/run`` installs it).
"""

import csv
import io
import re
import shutil
import subprocess

import numpy as np
import pytest

pytest.importorskip("meshcat")

from boomdyn import cli  # noqa: E402

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="Debian package chromium not installed"
)
W, H = 1000, 700
PANEL = (540, 190)  # the on-screen panel at the top left: x1, y1 [px]


@pytest.fixture(scope="module")
def result_csv(tmp_path_factory):
    """A 2 s run of the receiver displaced 0.5 m down (loads of 3-6 kN, the EB sliding)."""
    from boomdyn.analysis.trim import trim
    from boomdyn.sim.system import System
    from boomdyn.study.runner import run_case
    from boomdyn.study.scenario import parse_scenario

    s = System.build()
    scen = parse_scenario(
        {
            "name": "v",
            "title": "viewer page test",
            "horizon_s": 2.0,
            "cases": [{"name": "down", "displacement_m": [0.0, 0.0, 0.5]}],
        },
        "-",
    )
    r = run_case(s, trim(s), scen, scen.cases[0]).result
    p = tmp_path_factory.mktemp("fig_like") / "down_0.5.csv"
    r.to_csv(p)
    return p


def view(capsys, *argv):
    rc = cli.main(["view", *map(str, argv)])
    out, err = capsys.readouterr()
    return rc, out, err


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _write(rows, path):
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    path.write_text(buf.getvalue())
    return path


# -- the page ---------------------------------------------------------------------------------


def test_html_page_is_written_without_a_server(result_csv, tmp_path, capsys, monkeypatch):
    import viewer.server

    def no_server(*a, **k):
        raise AssertionError("view --html started a meshcat server")

    monkeypatch.setattr(viewer.server.OwnedViewer, "__init__", no_server)
    page = tmp_path / "run.html"
    rc, out, err = view(capsys, result_csv, "--html", page)
    assert rc == 0, err
    text = page.read_text()
    assert "server pid" not in out and "127.0.0.1" not in out
    title = re.search(r"<title>(.*?)</title>", text).group(1)
    assert title == f"boomdyn: {result_csv.parent.name}/down_0.5"  # names the run
    assert text.count("handle_command_bytearray(new Uint8Array") > 20  # the scene is inline
    assert "http" not in re.sub(r"<script>.*?</script>", "", text, flags=re.S)  # no fetch out


@pytest.mark.parametrize("case", ["missing_folder", "directory", "folder_is_a_file"])
def test_html_target_errors_are_one_clean_line(result_csv, tmp_path, capsys, case):
    target = {
        "missing_folder": tmp_path / "no" / "such" / "run.html",
        "directory": tmp_path,
        "folder_is_a_file": result_csv / "run.html",
    }[case]
    rc, out, err = view(capsys, result_csv, "--html", target)
    assert rc == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "--html" in err, err
    assert ".tmp" not in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # nothing written


def _chromium(args, url, tmp_path, name):
    prof = tmp_path / f"chrome-{name}"
    out = subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-unsafe-swiftshader",
            "--use-angle=swiftshader",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={prof}",
            f"--window-size={W},{H}",
            *args,
            url,
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return out.stdout


def screenshot(url, budget_ms, tmp_path, name):
    import matplotlib.image as mpimg

    png = tmp_path / f"{name}.png"
    _chromium([f"--virtual-time-budget={budget_ms}", f"--screenshot={png}"], url, tmp_path, name)
    return (mpimg.imread(str(png))[:, :, :3] * 255).astype(int)


@needs_chromium
def test_page_shows_time_loads_and_eb_state(result_csv, tmp_path, capsys):
    """After 1.5 s of (virtual) browser time the panel shows a time near 1.5 s and that sample's
    fx, fy, fz [kN, 2 decimals] and EB state, read from the CSV independently."""
    page = tmp_path / "run.html"
    assert view(capsys, result_csv, "--html", page)[0] == 0
    # the animation must have played (t left 0) and the panel followed it; how far it gets in a
    # virtual-time budget depends on the machine's load (0.16 s seen at load 6, 0 s once: the
    # scene not yet loaded), so a page still at t = 0 is loaded again with a longer budget
    for budget_ms in (1500, 5000, 15000):
        dom = _chromium(
            [f"--virtual-time-budget={budget_ms}", "--dump-dom"], page.as_uri(), tmp_path, "dom"
        )
        m = re.search(r'id="boomdyn-hud-values">(.*?)</span>', dom, re.S)
        assert m, "no on-screen values"
        text = m.group(1)
        got = re.fullmatch(
            r"t =\s+([\d.]+) s\nfx =\s+(-?[\d.]+) kN\nfy =\s+(-?[\d.]+) kN\n"
            r"fz =\s+(-?[\d.]+) kN\nEB (static|moving) \((stuck|sliding)\)",
            text,
        )
        assert got, text
        t = float(got.group(1))
        if t > 0.0:
            break
    assert 0.0 < t <= budget_ms / 1e3 + 0.5, text  # never ahead of the browser's clock
    rows = _rows(result_csv)
    k = int(np.argmin([abs(float(r["t_s"]) - t) for r in rows]))
    assert abs(float(rows[k]["t_s"]) - t) < 0.006  # the shown time is a sample's (2 decimals)
    for j, c in enumerate("xyz"):
        assert float(got.group(2 + j)) == pytest.approx(float(rows[k][f"f{c}_N"]) / 1e3, abs=0.006)
    assert got.group(5) == rows[k]["eb_state"]


def _urdf_without_receiver_visuals(tmp_path):
    from boomdyn.dynamics.model import default_urdf_path

    text = default_urdf_path().read_text()
    head, sep, tail = text.partition('<link name="receiver">')
    body, end, rest = tail.partition("</link>")
    body = re.sub(r"<visual>.*?</visual>", "", body, flags=re.S)
    assert sep and end and "<visual>" in tail
    p = tmp_path / "no_receiver_visuals.urdf"
    p.write_text(head + sep + body + end + rest)
    return p


def _arrow_pixels(rows, tmp_path, capsys, urdf=None):
    """Pixels of the load arrow at t = 0: the frame with the loads minus the frame without."""
    tag = "bare" if urdf else "full"
    shots = []
    for name, rs in (
        ("loads", rows),
        ("no_loads", [dict(r, fx_N=0, fy_N=0, fz_N=0) for r in rows]),
    ):
        csv_path = _write(rs, tmp_path / f"{name}_{tag}.csv")
        page = tmp_path / f"{name}_{tag}.html"
        extra = ["--urdf", urdf] if urdf else []
        assert view(capsys, csv_path, "--html", page, "--speed", "0.001", *extra)[0] == 0
        shots.append(screenshot(page.as_uri(), 300, tmp_path, f"{name}_{tag}"))
    arrow = np.abs(shots[0] - shots[1]).sum(axis=2) > 60
    arrow[: PANEL[1], : PANEL[0]] = False  # the panel's numbers differ too
    return arrow, shots[0]


@needs_chromium
def test_load_arrow_is_visible_outside_the_fuselage(result_csv, tmp_path, capsys):
    """At t = 0 the load is about 4.2 kN (2.4 kN fx, 3.4 kN fz in S_B, into the receiver): a 4.2 m
    arrow of the orange bin. Its whole area is what it covers with the receiver not drawn; with
    the receiver drawn at least 90 % of that must still show (before the fix the arrow started
    at the nozzle and ran into the fuselage: 732 of its pixels showed, about 60 %)."""
    rows = _rows(result_csv)
    seen, img = _arrow_pixels(rows, tmp_path, capsys)
    whole, _ = _arrow_pixels(rows, tmp_path, capsys, urdf=_urdf_without_receiver_visuals(tmp_path))
    assert whole.sum() > 400, f"arrow pixels with no receiver drawn: {whole.sum()}"
    assert seen.sum() >= 0.9 * whole.sum(), (seen.sum(), whole.sum())
    orange = (img[..., 0] > 200) & (img[..., 1] > 90) & (img[..., 1] < 160) & (img[..., 2] < 80)
    assert (seen & orange).sum() > 0.5 * seen.sum()  # the 3-6 kN bin's colour, unoccluded


# -- class 11: every number of the viewer's input ---------------------------------------------


def _damage(rows, line, **cols):
    out = [dict(r) for r in rows]
    out[line - 2].update({k: str(v) for k, v in cols.items()})
    return out


BAD_CSV = [  # (id, change to rows, words in the message)
    ("t_1e20", lambda R: _damage(R, 2, t_s="1e20"), "line 2: t_s: must be in"),
    ("t_inf", lambda R: _damage(R, 5, t_s="inf"), "line 5: t_s: must be finite"),
    ("t_nan", lambda R: _damage(R, 5, t_s="nan"), "line 5: t_s: must be finite"),
    ("t_negative", lambda R: _damage(R, 2, t_s="-1"), "line 2: t_s: must be in"),
    ("t_last_huge", lambda R: _damage(R, len(R) + 1, t_s="5e5"), "t_s: must be in"),
    ("t_repeats", lambda R: _damage(R, 3, t_s=R[0]["t_s"]), "line 3: t_s: time repeats"),
    ("angle_1e300", lambda R: _damage(R, 4, theta_deg="1e300"), "line 4: theta_deg: must be in"),
    ("angle_inf", lambda R: _damage(R, 4, phi_t_deg="-inf"), "line 4: phi_t_deg: must be finite"),
    ("l_huge", lambda R: _damage(R, 4, l_m="1e12"), "line 4: l_m: must be in"),
    ("load_inf", lambda R: _damage(R, 6, fz_N="inf"), "line 6: fz_N: must be finite"),
    ("load_1e20", lambda R: _damage(R, 6, fx_N="1e20"), "line 6: fx_N: must be in"),
    ("load_text", lambda R: _damage(R, 6, fy_N="lots"), "line 6: fy_N: expected a number"),
    ("load_empty", lambda R: _damage(R, 6, fy_N=""), "line 6: fy_N: expected a number"),
    ("hex_time", lambda R: _damage(R, 3, t_s="0x10"), "line 3: t_s: expected a number"),
]


@pytest.mark.parametrize("name,damage,words", BAD_CSV, ids=[b[0] for b in BAD_CSV])
def test_bad_csv_numbers_are_one_line(result_csv, tmp_path, capsys, name, damage, words):
    bad = _write(damage(_rows(result_csv)), tmp_path / "bad.csv")
    page = tmp_path / "page.html"
    rc, out, err = view(capsys, bad, "--html", page)
    assert rc == 2 and out == "", err
    assert len(err.strip().splitlines()) == 1 and words in err and str(bad) in err, err
    assert not page.exists() and not list(tmp_path.glob(".tmp-*"))


def test_nan_loads_of_a_failed_run_are_drawn_as_zero(result_csv, tmp_path, capsys):
    rows = _rows(result_csv)
    rows[-1].update(fx_N="nan", fy_N="nan", fz_N="nan")
    page = tmp_path / "page.html"
    assert view(capsys, _write(rows, tmp_path / "failed.csv"), "--html", page)[0] == 0
    assert '"fx":[' in page.read_text() and "null]" in page.read_text()


BAD_OPTIONS = [  # (id, options, words)
    ("speed_1e-310", ["--speed", "1e-310"], "--speed: must be a number in 0.001 ... 1000"),
    ("speed_0", ["--speed", "0"], "--speed"),
    ("speed_negative", ["--speed", "-1"], "--speed"),
    ("speed_nan", ["--speed", "nan"], "--speed"),
    ("speed_inf", ["--speed", "inf"], "--speed"),
    ("speed_1e300", ["--speed", "1e300"], "--speed"),
    ("hold_nan", ["--hold", "nan"], "--hold: must be a number of seconds"),
    ("hold_inf", ["--hold", "inf"], "--hold"),
    ("hold_negative", ["--hold", "-1"], "--hold"),
    ("hold_1e9", ["--hold", "1e9"], "--hold"),
    ("speed_text", ["--speed", "fast"], "--speed"),
]


@pytest.mark.parametrize("name,opts,words", BAD_OPTIONS, ids=[b[0] for b in BAD_OPTIONS])
def test_bad_options_are_one_line(result_csv, tmp_path, capsys, name, opts, words):
    """Checked before any server starts (no --html here: the live replay path)."""
    rc, out, err = view(capsys, result_csv, *opts)
    assert rc == 2 and out == "", err
    assert len(err.strip().splitlines()) == 1 and words in err, err


def test_sample_and_frame_counts_are_bounded(result_csv, tmp_path, capsys, monkeypatch):
    import viewer.replay as replay

    rows = _rows(result_csv)
    monkeypatch.setattr(replay, "MAX_SAMPLES", len(rows) - 1)
    rc, _, err = view(capsys, result_csv, "--html", tmp_path / "a.html")
    assert rc == 2 and f"more than {len(rows) - 1} samples" in err
    monkeypatch.undo()
    # 2 s at the slowest speed: 2 / 1e-3 * 30 = 60,000 frames, inside the bound; a long run is not
    long = [dict(r, t_s=str(float(r["t_s"]) * 1000.0)) for r in rows]  # 2000 s
    rc, _, err = view(capsys, _write(long, tmp_path / "long.csv"), "--html", tmp_path / "b.html")
    assert rc == 0, err
    rc, _, err = view(
        capsys, tmp_path / "long.csv", "--html", tmp_path / "c.html", "--speed", "0.001"
    )
    assert rc == 2 and "frames of replay" in err and "--speed" in err, err
    assert not (tmp_path / "c.html").exists()


def test_live_replay_holds_briefly_and_stops(result_csv, capsys):
    """The live path with a short --hold (the server starts and is stopped)."""
    rc, out, err = view(capsys, result_csv, "--hold", "0.1")
    assert rc == 0, err
    pid = int(re.search(r"server pid (\d+)", out).group(1))
    with pytest.raises(ProcessLookupError):
        import os

        os.kill(pid, 0)
