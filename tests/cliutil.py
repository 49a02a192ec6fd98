"""Helpers of the tests that run boomdyn's command line in-process."""

import signal


def one_line(stderr: str) -> str:
    """The one line of ``stderr`` (asserted: exactly one, no traceback)."""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    return lines[0]


def cli(capsys, *args) -> tuple:
    """Run the CLI in this process (imports paid once): (exit status, stderr)."""
    from boomdyn.cli import main

    capsys.readouterr()
    term = signal.getsignal(signal.SIGTERM)
    try:
        rc = main([str(a) for a in args])
    finally:
        signal.signal(signal.SIGTERM, term)  # the commands install their own handler
    return rc, capsys.readouterr().err
