"""The defects a newcomer meets first (issue 12) and the viewer's input gaps (issue 13, class 11).

Each test failed on the code before its fix: ``boomdyn modes --json`` crashed on a numpy bool and
called the heading's zero eigenvalue "UNSTABLE, t_double inf"; there was no ``--version``; bare
``boomdyn`` was a usage error; options had no units or defaults and commands no example; a partial
parameter file failed on the missing tables; ``view --html`` started a server, gave no page title
and no on-screen values; hostile viewer inputs ended in tracebacks or were accepted.
"""

import argparse
import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from boomdyn import cli
from boomdyn.base.errors import ConfigError
from boomdyn.base.params import load_config

ROOT = Path(__file__).resolve().parents[1]


def run_cli(capsys, *argv):
    rc = cli.main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


# -- modes ------------------------------------------------------------------------------------


def test_modes_json_is_strict_json_and_heading_is_neutral(capsys):
    rc, out, err = run_cli(capsys, "modes", "--json")
    assert rc == 0, err
    modes = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-standard JSON {c}"))
    labels = {m["linearization"] for m in modes}
    assert len(labels) == 6, labels  # free receiver x2, coupled static/moving x2
    heading = [m for m in modes if m["name"] == "heading"]
    assert len(heading) == 2  # bare and augmented free receiver: psi does not enter the dynamics
    for m in heading:
        assert m["real"] == 0.0 and m["stability"] == "neutral" and m["stable"] is False
        assert m["time_to_double_or_half_s"] is None and m["damping"] is None
    # every other mode is graded by the sign of its real part
    for m in modes:
        if m["stability"] != "neutral":
            assert (m["stability"] == "stable") == (m["real"] < 0) == m["stable"]


def test_modes_table_calls_a_zero_eigenvalue_neutral():
    from boomdyn.analysis.modes import modes_of

    A = [[0.0, 0.0], [0.0, -2.0]]  # eigenvalues exactly 0 and -2
    zero, decay = sorted(modes_of(A, ("a", "b"), 2), key=lambda m: m.eigenvalue.real)[::-1]
    assert zero.stability == "neutral" and "NEUTRAL" in zero.line()
    assert "UNSTABLE" not in zero.line() and "inf" not in zero.line()
    assert decay.stability == "stable" and "t_half" in decay.line()
    assert json.dumps(zero.to_dict(), allow_nan=False)


# -- the command line -------------------------------------------------------------------------


def test_version(capsys):
    from boomdyn import __version__

    with pytest.raises(SystemExit) as ei:
        cli.build_parser().parse_args(["--version"])
    assert ei.value.code == 0
    assert capsys.readouterr().out.strip() == f"boomdyn {__version__}"
    rc, out, _ = run_cli(capsys, "--version")
    assert rc == 0 and out.strip() == f"boomdyn {__version__}"
    meta = (ROOT / "pyproject.toml").read_text()
    assert f'version = "{__version__}"' in meta  # one version


def test_bare_boomdyn_prints_the_help_and_exits_0():
    out = subprocess.run([sys.executable, "-m", "boomdyn.cli"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("usage: boomdyn") and out.stderr == ""
    for name in cli.COMMANDS:
        assert re.search(rf"^\s+{name}\b", out.stdout, re.M), name


def test_top_level_description_is_whole(capsys):
    rc, out, _ = run_cli(capsys, "--help")
    assert rc == 0
    text = " ".join(out.split())
    assert " ".join(cli.DESCRIPTION.split()) in text  # not cut at the first line
    assert cli.DESCRIPTION.rstrip().endswith(".")
    assert "boomdyn COMMAND --help" in text


def _subparsers():
    ap = cli.build_parser()
    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices


NUMERIC = (int, float)


def _is_number_option(action):
    if action.type in NUMERIC:
        return True
    try:  # argparse type functions of boomdyn.base.args: does it take "1"?
        return action.type is not None and isinstance(action.type("1"), NUMERIC)
    except (argparse.ArgumentTypeError, TypeError, ValueError):
        return False


def test_every_subcommand_help_explains_itself():
    choices = _subparsers()
    assert set(choices) == set(cli.COMMANDS), "a subcommand without a description and example"
    for name, p in choices.items():
        text = p.format_help()
        desc = " ".join((p.description or "").split())
        assert desc.endswith(".") and len(desc) > 30, (name, desc)  # one sentence of what it does
        assert re.search(rf"examples?:\n\s+boomdyn {name}\b", text), (name, p.epilog)
        for a in p._actions:
            if not a.option_strings or isinstance(a, argparse._HelpAction):
                continue
            h = " ".join((a.help or "").split())
            assert "default" in h, f"{name} {a.option_strings[-1]}: no default in {h!r}"
            if _is_number_option(a):
                assert re.search(r"\[[^\]]+\]", h), f"{name} {a.option_strings[-1]}: no unit: {h!r}"


def test_every_help_example_parses():
    ap = cli.build_parser()
    for name, (_, examples) in cli.COMMANDS.items():
        for ex in examples:
            argv = shlex.split(ex.split(">")[0])
            assert argv[0] == "boomdyn" and argv[1] == name
            args = ap.parse_args(argv[1:])
            assert args.command == name


# -- partial parameter files ------------------------------------------------------------------


def test_partial_parameter_file_overlays_the_reference(tmp_path):
    p = tmp_path / "friction.toml"
    p.write_text("[friction]\nF0_N = 1600\n")
    c, ref = load_config(p), load_config()
    assert c.friction.F0 == 1600.0 and c.friction.Fk == ref.friction.Fk
    assert c.flight == ref.flight and c.boom_aero == ref.boom_aero
    q = tmp_path / "mach.toml"
    q.write_text("[flight]\nmach = 0.6\n[boom_aero.elevator]\narea_m2 = 2.0\n")
    c = load_config(q)
    assert c.flight.mach == 0.6 and c.flight.altitude == ref.flight.altitude
    assert c.boom_aero.elevator.area == 2.0 and c.boom_aero.rudder == ref.boom_aero.rudder
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    assert load_config(empty) == ref


@pytest.mark.parametrize(
    "text,key,reason",
    [
        ("[friction]\nF0 = 1600\n", "friction.F0", "unknown key"),
        ("[frictoin]\nF0_N = 1600\n", "frictoin", "did you mean 'friction'"),
        ("flight = 3\n", "flight", "expected a table"),
        ("[friction]\nF0_N = -1\n", "friction.F0_N", ">= 0"),
        ("[envelope]\nl_min_m = 9.0\n", "envelope.l_max_m", "wrong order"),  # with the reference
        ("[boom_aero.elevator]\nspan = 2\n", "boom_aero.elevator.span", "unknown key"),
    ],
)
def test_partial_file_errors_are_one_line(tmp_path, text, key, reason):
    p = tmp_path / "p.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as ei:
        load_config(p)
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith(f"{p}: ") and key in msg and reason in msg, msg


def test_one_table_parameter_file_trims(tmp_path, capsys):
    p = tmp_path / "friction.toml"
    p.write_text("[friction]\nF0_N = 1600\n")
    rc, out, err = run_cli(capsys, "trim", "--json", "--config", str(p))
    assert rc == 0, err
    d = json.loads(out)
    assert d["success"] is True
    # the trim's telescope force does not depend on F0 while the EB holds (|F12x| < F0)
    rc, ref, _ = run_cli(capsys, "trim", "--json")
    assert abs(d["f12x_N"] - json.loads(ref)["f12x_N"]) < 1e-6 * 1600


# -- the repository ---------------------------------------------------------------------------


def test_mujoco_log_is_not_in_git_and_ignored():
    tracked = subprocess.run(
        ["git", "ls-files", "MUJOCO_LOG.TXT"], cwd=ROOT, capture_output=True, text=True
    )
    if tracked.returncode != 0:
        pytest.skip("not a git checkout")
    assert tracked.stdout.strip() == ""
    ignored = subprocess.run(["git", "check-ignore", "-q", "MUJOCO_LOG.TXT"], cwd=ROOT)
    assert ignored.returncode == 0


def _make_recipe(target):
    """The commands of a Makefile target as make would run them (dry run, no stamp)."""
    out = subprocess.run(
        ["make", "-n", "-B", "-f", "Makefile", target, "PY=python3"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    return out.stdout


def test_make_demo_installs_runtime_and_viewer_only():
    demo = _make_recipe("demo")
    # runtime + the user-facing extras the README uses: the viewer and pandas (to_dataframe)
    assert "-e '.[viewer,pandas]'" in demo or '-e ".[viewer,pandas]"' in demo, demo
    assert "[dev]" not in demo and "pytest" not in demo
    test = _make_recipe("test")
    assert "[dev]" in test
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    user = " ".join(extras["viewer"] + extras["pandas"])
    for pkg in ("mujoco", "pybullet", "pytest", "ruff"):
        assert pkg not in user and any(pkg in d for d in extras["dev"]), pkg


def test_docs_conventions_exist_and_are_pointed_to():
    conv = ROOT / "docs" / "conventions.md"
    assert conv.is_file() and "nozzle" in conv.read_text().lower()
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for m in re.finditer(r"[\w./-]*conventions\.md", doc.read_text()):
            target = (doc.parent / m.group(0)).resolve()
            assert target == conv.resolve(), f"{doc.name}: {m.group(0)} is not docs/conventions.md"


def test_one_joint_order_in_every_doc():
    """Every tuple of the six coordinates written in the docs is COORDINATES' order."""
    from boomdyn.dynamics.kinematics import COORDINATES

    names = set(COORDINATES)
    docs = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    seen = 0
    for doc in docs:
        for m in re.finditer(r"\(?`?(\w+)`?(?:,\s*`?(\w+)`?){5}", doc.read_text()):
            words = re.findall(r"\w+", m.group(0))
            if set(words) == names:
                seen += 1
                assert tuple(words) == COORDINATES, f"{doc.name}: {m.group(0)}"
    assert seen >= 2


def test_output_into_a_closed_pipe_is_not_an_error():
    """``boomdyn modes | head -2`` printed "boomdyn: error: ?: Broken pipe": the reader leaving
    early is not an error of the command."""
    out = subprocess.run(
        ["bash", "-c", f"'{sys.executable}' -m boomdyn.cli modes | head -2"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.stdout.startswith("trim: theta"), out.stdout
    assert out.stderr == "", out.stderr


# -- the slow first use says what it does (issue 24) ------------------------------------------


def test_kane_derivation_says_what_it_does_once(tmp_path, monkeypatch, capsys):
    """The first ``boomdyn check`` or Kane run derived the equations in sympy for minutes
    without a word: the derivation prints one line on stderr (what, how long, where cached),
    once per process; reading the cache prints nothing."""
    from boomdyn.dynamics import kane

    monkeypatch.setenv("BOOMDYN_CACHE", str(tmp_path))
    monkeypatch.setattr(kane, "_timings", {})
    monkeypatch.setattr(kane, "_generate", lambda moving: f"def f():\n    return {moving}\n")
    assert kane.load_generated(False)["f"]() is False
    assert kane.load_generated(True)["f"]() is True
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1, err
    assert "Kane" in err and "sympy" in err and "min" in err and str(tmp_path) in err, err
    monkeypatch.setattr(kane, "_timings", {})
    kane.load_generated(False)  # cached now: silent
    kane.load_generated(True)
    assert capsys.readouterr().err == ""


def test_check_with_a_warm_cache_is_silent_on_stderr(capsys):
    rc = cli.main(["check", "--states", "1"])
    out, err = capsys.readouterr()
    assert rc == 0 and "ok" in out
    assert err == "", err


@pytest.mark.slow
def test_first_check_in_an_empty_cache_says_so(tmp_path):
    env = dict(__import__("os").environ, BOOMDYN_CACHE=str(tmp_path))
    p = subprocess.run(
        [sys.executable, "-m", "boomdyn.cli", "check", "--states", "1"],
        capture_output=True,
        text=True,
        env=env,
        timeout=1800,
    )
    assert p.returncode == 0, p.stderr
    said = [ln for ln in p.stderr.splitlines() if "Kane" in ln]
    assert len(said) == 1 and said[0].startswith("boomdyn: deriving the Kane model's"), p.stderr


# -- docs that point outside the repository (issue 24) ----------------------------------------

#: Markdown files the programs write (named in the docs as outputs, not as references)
WRITTEN_MD = {"report.md", "summary.md"}


def _doc_sources():
    yield ROOT / "README.md"
    yield from sorted((ROOT / "docs").rglob("*.md"))
    yield from sorted((ROOT / "docs").rglob("*.py"))
    for pkg in ("boomdyn", "aero", "viewer"):
        yield from sorted((ROOT / pkg).rglob("*.py"))


def test_docs_cite_only_files_inside_the_repository():
    """docs/environment.md and boomdyn/sim/protocols.py cited ``/work/contract.md``,
    boomdyn/dynamics/coupled.py ``pinocchio-notes.md``: files no clone has. Every ``*.md`` a doc
    or docstring names exists in the repository, and none names an absolute path of a machine."""
    bad = []
    for src in _doc_sources():
        text = src.read_text()
        for m in re.finditer(r"(?<![\w/.-])(/(?:work|home|root|Users|tmp)/[\w./-]+)", text):
            bad.append(f"{src.relative_to(ROOT)}: {m.group(1)}")
        for m in re.finditer(r"(?<![\w/.-])([\w./-]*[\w-]\.md)\b", text):
            name = m.group(1)
            if Path(name).name in WRITTEN_MD or name.startswith(("http", "out/", "DIR/")):
                continue
            if not any((base / name).is_file() for base in (ROOT, src.parent, ROOT / "docs")):
                bad.append(f"{src.relative_to(ROOT)}: {name}")
    assert not bad, bad


# -- what boomdyn modes says about unstable modes (issue 24) ----------------------------------


@pytest.mark.parametrize("control", [None, "station_keeping", "none"])
def test_modes_footer_counts_the_unstable_modes_it_printed(control, capsys):
    """ "Unstable modes are explained in docs/modes.md" was printed when no mode was unstable
    (the station-keeping receiver): the last line counts the UNSTABLE rows of the table."""
    argv = ["modes"] + ([] if control is None else ["--receiver-control", control])
    rc, out, err = run_cli(capsys, *argv)
    assert rc == 0, err
    rows = [ln for ln in out.splitlines() if "zeta" in ln or "NEUTRAL" in ln]
    unstable = sum("UNSTABLE" in ln for ln in rows)
    last = out.strip().splitlines()[-1]
    if unstable:
        assert last.startswith(f"{unstable} unstable mode"), last
    else:
        assert last.startswith("No mode is unstable"), last
    if control == "station_keeping":  # docs/control.md: every coupled mode damped
        assert unstable == 0


def test_report_stability_paragraph_follows_the_mode():
    from types import SimpleNamespace

    from boomdyn.study.paper import stability_lines

    def mode(re_):
        return SimpleNamespace(
            eigenvalue=complex(re_, 0.5),
            stability="unstable" if re_ > 0 else "stable",
            time_to_double_or_half=1.0,
        )

    assert "divergence (+0.090" in stability_lines(SimpleNamespace(lateral=mode(0.09)))[0]
    text = stability_lines(SimpleNamespace(lateral=mode(-0.2)))[0]
    assert "not fully stable" not in text and "stable or neutral" in text, text


# -- docs that disagree with behaviour (issue 24) ---------------------------------------------

NUMBER_WORDS = "one two three four five six seven eight nine ten eleven twelve".split()


def _help_texts() -> str:
    ap = cli.build_parser()
    return ap.format_help() + "".join(p.format_help() for p in _subparsers().values())


def test_no_doc_hard_codes_the_number_of_scenarios(capsys):
    """ "the six built-in scenarios" (the study ran seven): the docs and --help give no count of
    scenarios; ``boomdyn scenarios`` and ``boomdyn study`` say it, from the packaged files."""
    from boomdyn.study.paper import study_names
    from boomdyn.study.scenario import builtin_names

    counted = re.compile(
        rf"\b({'|'.join(NUMBER_WORDS)}|\d+) (?:built-in |paper'?s'? |packaged |of the )*"
        r"scenarios\b",
        re.I,
    )
    texts = {
        doc.name: doc.read_text() for doc in [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]
    }
    texts["--help"] = _help_texts()
    for name, text in texts.items():
        assert not counted.search(text), f"{name}: {counted.search(text).group(0)!r}"
    rc, out, _ = run_cli(capsys, "scenarios")
    first = out.splitlines()[0]
    assert rc == 0 and first.startswith(f"{len(builtin_names())} built-in scenarios"), first
    assert f"runs {len(study_names())} of them" in first, first
    listed = [ln.split()[0] for ln in out.splitlines()[1:] if not ln.startswith(" ")]
    assert listed == builtin_names()
    outside = [ln.split()[0] for ln in out.splitlines() if ln.endswith("(not in the study)")]
    assert sorted(outside) == sorted(set(builtin_names()) - set(study_names()))


def test_z_down_is_said_next_to_every_displacement():
    """The sign of ``displacement_m`` (S_T, z down) is stated where the key is written."""
    from boomdyn.study import scenario

    doc = scenario.__doc__
    line = next(ln for ln in doc.splitlines() if "displacement_m =" in ln)
    nxt = doc.splitlines()[doc.splitlines().index(line) + 1]
    assert "z DOWN" in line + nxt or "z down" in line + nxt, line
    for ln in (ROOT / "README.md").read_text().splitlines():
        if re.match(r"\s*displacement(_z)?_m\s*=", ln):
            assert "down" in ln, ln
    run_help = _subparsers()["run"].format_help()
    assert "z down" in " ".join(run_help.split())
    # the example that called fig7 "0.3 m down": fig7 is 0.1 m up (z = -0.1), 0.1 m/s right
    fig7 = scenario.load_scenario("fig7").cases[0]
    assert tuple(fig7.displacement) == (0.0, 0.0, -0.1) and tuple(fig7.velocity) == (0.0, 0.1, 0.0)
    ex = (ROOT / "docs" / "examples" / "user_controller.py").read_text()
    assert "0.3 m down" not in ex and "0.1 m up" in ex and "0.1 m/s right" in ex


def _python_sources() -> list:
    """(name, code) of the Python the docs give: README and docs/*.md python blocks, and the
    docs/examples scripts."""
    out = []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for k, block in enumerate(
            re.findall(r"^```python\n(.*?)^```", doc.read_text(), flags=re.M | re.S)
        ):
            out.append((f"{doc.name} block {k}", block))
    for ex in sorted((ROOT / "docs" / "examples").glob("*.py")):
        out.append((ex.name, ex.read_text()))
    return out


def test_the_public_api_is_spelled_one_way_in_the_docs():
    """README and the examples called the same functions three ways (``disturbed_state``
    imported from boomdyn.sim.disturbance or ``boomdyn.disturbed_state``, on ``system.model``
    or ``system.model.geometry``, positional or keyword; ``simulate(system.plant, ...)`` and
    ``simulate(system, ...)``; ``trim`` with and without ``raise_on_failure``): one spelling."""
    import ast

    first_arg = dict(
        trim="system", simulate="system", linearize="system", disturbed_state="system.model"
    )
    seen = dict.fromkeys(first_arg, 0)
    for name, code in _python_sources():
        tree = ast.parse(code)
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("boomdyn"):
                imported = {a.name for a in node.names} & set(first_arg)
                assert not imported, f"{name}: from {node.module} import {imported}"
            if not isinstance(node, ast.Call):
                continue
            f = node.func
            if not (isinstance(f, ast.Attribute) and f.attr in first_arg):
                continue
            if not (isinstance(f.value, ast.Name) and f.value.id == "boomdyn"):
                continue
            call = ast.unparse(node)
            seen[f.attr] += 1
            assert node.args and ast.unparse(node.args[0]) == first_arg[f.attr], f"{name}: {call}"
            kws = {k.arg: ast.unparse(k.value) for k in node.keywords}
            if f.attr == "trim":
                assert kws.get("raise_on_failure") == "True", f"{name}: {call}"
            if f.attr == "disturbed_state":
                assert len(node.args) == 2 and "dp_T" in kws, f"{name}: {call}"
            if f.attr == "linearize":
                assert len(node.args) >= 3, f"{name}: {call} (say the EB state)"
            if f.attr == "simulate":
                assert {"inputs", "envelope"} <= set(kws), f"{name}: {call}"
    assert all(seen.values()), seen


def test_event_rows_are_flagged_and_documented():
    """A run's rows are the output grid plus one row per event between grid times (an RMS over
    every row weights them): ``on_grid()`` and the DataFrame's ``on_grid`` column give the
    evenly spaced rows; the scenario docs, the README and to_dataframe's docstring say so."""
    import numpy as np

    import boomdyn

    system = boomdyn.System.build()
    tr = boomdyn.trim(system, raise_on_failure=True)
    y0 = boomdyn.disturbed_state(system.model, tr.q, dp_T=(0.0, 0.0, 0.3))
    r = boomdyn.simulate(
        system,
        y0,
        5.0,
        inputs=tr.inputs,
        envelope=system.config.envelope,
        options=boomdyn.SimOptions(output_dt=0.02),
    )
    on = r.on_grid()
    assert (~on).sum() >= 3  # the telescope switches in this case
    np.testing.assert_allclose(np.diff(r.t[on]), 0.02, rtol=0, atol=1e-12)
    assert set(r.t[~on]) <= {e.t for e in r.events}
    pd = pytest.importorskip("pandas")
    df = r.to_dataframe()
    assert df["on_grid"].dtype == bool and isinstance(df, pd.DataFrame)
    assert (df["on_grid"].to_numpy() == on).all()
    assert len(df[df.on_grid]) == int(round(5.0 / 0.02)) + 1
    from boomdyn.study import scenario

    for text in (scenario.__doc__, (ROOT / "README.md").read_text(), r.to_dataframe.__doc__):
        flat = " ".join(text.split())
        assert "on_grid" in flat and "RMS" in flat, text[:200]


def test_every_public_callable_has_a_docstring():
    """``boomdyn.run_scenario`` had none: every public name that is called says what it does;
    run_scenario (numpy style) its parameters and what it returns."""
    import inspect

    import boomdyn

    missing = [
        n
        for n in boomdyn.__all__
        if callable(getattr(boomdyn, n)) and not (inspect.getdoc(getattr(boomdyn, n)) or "")
    ]
    assert not missing, missing
    doc = inspect.getdoc(boomdyn.run_scenario)
    for section in ("Parameters", "Returns", "progress", "ScenarioRun"):
        assert section in doc, section
