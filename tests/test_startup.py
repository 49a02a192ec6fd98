"""Start-up cost: the command line's parser loads none of the heavy libraries (issue 18).

``boomdyn --help`` and every ``boomdyn COMMAND --help`` used to import Pinocchio and numba (the
command modules imported the simulator at module level): ~0.4 s before the first line of help.
The checks run in fresh interpreters, so what another test imported does not count.
"""

from __future__ import annotations

import subprocess
import sys

#: libraries that cost 0.1-0.7 s each to import and that no parser needs
HEAVY = ("pinocchio", "numba", "llvmlite", "matplotlib", "sympy", "scipy", "pandas", "meshcat")


def _imported(stderr: str) -> set:
    """Top-level package names in ``python -X importtime`` output."""
    names = set()
    for line in stderr.splitlines():
        if line.startswith("import time:") and "|" in line:
            names.add(line.rsplit("|", 1)[1].strip().split(".")[0])
    return names


def test_help_imports_nothing_heavy():
    """``boomdyn --help`` (the real entry point, in a fresh process) loads no heavy library."""
    p = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "boomdyn.cli", "--help"],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0 and "usage: boomdyn" in p.stdout, p.stderr[-2000:]
    names = _imported(p.stderr)
    assert "boomdyn" in names and "argparse" in names  # the parse of -X importtime works
    assert not names & set(HEAVY), sorted(names & set(HEAVY))


def test_every_command_help_imports_nothing_heavy():
    """Registering every subcommand and formatting each one's help loads no heavy library: a
    command imports what it uses inside its function."""
    code = f"""
import argparse, sys
from boomdyn.cli import build_parser
ap = build_parser()
sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
assert len(sub.choices) >= 8, sorted(sub.choices)
for name, p in sub.choices.items():
    assert p.format_help().startswith("usage: boomdyn " + name), name
heavy = sorted({{m.split(".")[0] for m in sys.modules}} & set({HEAVY!r}))
print(",".join(heavy) or "none")
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.strip() == "none", p.stdout


def test_run_without_plots_never_loads_matplotlib(tmp_path):
    """``boomdyn run --no-plots`` draws nothing and imports no matplotlib; with its plot, the
    figure is drawn on an Agg canvas without pyplot (no GUI backend, nothing selected)."""
    scen = tmp_path / "tiny.toml"
    scen.write_text(
        'name = "tiny"\ntitle = "start-up check"\nhorizon_s = 0.05\n'
        '[[cases]]\nname = "up"\ndisplacement_m = [0.0, 0.0, -0.1]\n'
    )
    code = f"""
import sys
from boomdyn.cli import main
assert main(["run", {str(scen)!r}, "--out", {str(tmp_path / "a")!r}, "--no-plots"]) == 0
print("matplotlib" in sys.modules)
assert main(["run", {str(scen)!r}, "--out", {str(tmp_path / "b")!r}]) == 0
print("matplotlib.pyplot" in sys.modules)
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.split() == ["False", "False"], p.stdout
    assert (tmp_path / "a" / "up.csv").exists() and not (tmp_path / "a" / "tiny.png").exists()
    assert (tmp_path / "b" / "tiny.png").exists()


def test_command_lines_match_their_modules():
    """The one-line help that ``boomdyn.cli`` gives a command it does not import (when another
    command runs) is the line that command's module registers: the listing cannot drift."""
    import argparse

    from boomdyn import cli

    sub = next(a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    registered = {a.dest: a.help for a in sub._choices_actions}
    for name, (_mod, line) in cli.MODULE_COMMANDS.items():
        assert registered[name] == line, name
    for name in cli.BUILTIN_COMMANDS:
        assert name in registered


def test_a_command_imports_only_its_own_module(tmp_path):
    """``boomdyn run`` builds its parser without importing the sweep, Monte Carlo, gusts or
    check modules (tens of ms of start-up); ``boomdyn sweep --help`` still gets the sweep's
    options, and an unknown command still lists every command."""
    scen = tmp_path / "tiny.toml"
    scen.write_text('name = "tiny"\ntitle = "t"\nhorizon_s = 0.05\n[[cases]]\nname = "up"\n')
    others = ["boomdyn.study.sweep", "boomdyn.study.montecarlo", "boomdyn.study.campaign",
              "boomdyn.analysis.check"]  # fmt: skip
    code = f"""
import sys
from boomdyn.cli import main
assert main(["run", {str(scen)!r}, "--out", {str(tmp_path / "a")!r}, "--no-plots"]) == 0
print(sorted(m for m in {others!r} if m in sys.modules))
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.split("\n")[-2] == "[]", p.stdout
    p = subprocess.run(
        [sys.executable, "-m", "boomdyn.cli", "sweep", "--help"], capture_output=True, text=True
    )
    assert p.returncode == 0 and "--workers" in p.stdout, p.stdout
    p = subprocess.run([sys.executable, "-m", "boomdyn.cli", "rnu"], capture_output=True, text=True)
    assert p.returncode == 2 and "montecarlo" in p.stderr and "sweep" in p.stderr, p.stderr
