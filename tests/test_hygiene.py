"""Hygiene of a command and of the suite (issue 25): a command run in-process leaves no signal
handler of its own behind, and no test measures wall-clock time (timings belong in
``make bench``; a test that must show work does not grow counts it: ``python_calls``)."""

import ast
import signal
from pathlib import Path

from boomdyn import cli

TESTS = Path(__file__).resolve().parent


def _sentinel(signum, frame):  # pragma: no cover - never called
    raise AssertionError("not a handler to run")


def test_a_command_in_process_restores_the_signal_handlers(tmp_path):
    old = {s: signal.signal(s, _sentinel) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        out = tmp_path / "g.csv"
        argv = ["gusts", "--level", "light", "--seed", "1", "--duration-s", "1", "--out", str(out)]
        assert cli.main(argv) == 0  # installs its SIGTERM handler while it writes
        assert cli.main(["gusts", "--level", "light"]) == 2  # an argument error too
        for s in (signal.SIGTERM, signal.SIGINT):
            assert signal.getsignal(s) is _sentinel
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def test_no_test_reads_a_speed_clock():
    """``time.perf_counter`` and ``time.process_time`` measure speed: none in the suite."""
    bad = []
    for f in sorted(TESTS.glob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Attribute) and node.attr in ("perf_counter", "process_time"):
                bad.append(f"{f.name}:{node.lineno}")
    assert not bad, bad
