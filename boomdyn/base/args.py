"""Command-line argument checks shared by the subcommands: argparse types, the output-folder probe
and SIGTERM as a clean exit. Each failure is one line (exit status 2, nothing written)."""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path

from boomdyn.base.errors import ConfigError

#: the figure file formats of every command that draws figures
PLOT_FORMATS = ("png", "svg", "pdf")


def add_format_option(parser) -> None:
    """The ``--format`` option of every command that draws figures (run, study, sweep)."""
    parser.add_argument(
        "--format",
        choices=PLOT_FORMATS,
        default="png",
        help="figure file format: png (default), svg or pdf",
    )


def whole_number(lo: int, hi: int | None = None):
    """argparse type: an integer in [lo, hi] (no upper bound when ``hi`` is None)."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if n < lo or (hi is not None and n > hi):
            bound = f">= {lo}" if hi is None else f"{lo} ... {hi}"
            raise argparse.ArgumentTypeError(f"must be {bound}, got {n}")
        return n

    return parse


def positive_number(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        x = float(text)
    except ValueError:
        x = math.nan
    if not (x > 0 and math.isfinite(x)):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return x


def _check_path_text(path, flag: str) -> None:
    """An empty path, a component longer than the file system allows, or a path that cannot be
    looked up (a loop of symbolic links, a dangling link where a folder is needed): one line."""
    text = os.fspath(path)
    if text == "":
        raise ConfigError("<command line>", flag, "empty path")
    for part in Path(text).parts:
        if len(os.fsencode(part)) > 255:
            raise ConfigError(
                "<command line>",
                flag,
                f"{text}: a name of {len(os.fsencode(part))} bytes (at most 255)",
            )


def _lookup_error(path: Path, flag: str) -> None:
    """``path`` or an ancestor that cannot be looked up (ELOOP, EACCES, ENAMETOOLONG): one line;
    a dangling symbolic link where a folder is to be made, too."""
    for p in (path, *path.parents):
        try:
            os.stat(p)
        except FileNotFoundError:
            if os.path.islink(p):
                raise ConfigError(
                    "<command line>", flag, f"{p} is a symbolic link to nothing"
                ) from None
            continue
        except NotADirectoryError:
            continue  # reported below, at the ancestor that is a file
        except OSError as exc:
            raise ConfigError("<command line>", flag, f"cannot use {p}: {exc.strerror}") from None
        return


def output_dir(text: str | None, default: Path, flag: str = "--out") -> Path:
    """The output folder an option names (``default`` when it is not given); an empty one is
    refused (it is no folder, and would be this one)."""
    if text is None:
        return default
    _check_path_text(text, flag)
    return Path(text)


def check_writable_dir(path: Path, flag: str) -> None:
    """Fail before any work (one line, exit 2) if results cannot be written under ``path``; the
    probe leaves nothing behind."""
    _check_path_text(path, flag)
    path = Path(os.path.abspath(path))
    _lookup_error(path, flag)
    if path.exists() and not path.is_dir():
        raise ConfigError("<command line>", flag, f"{path} exists and is not a directory")
    anc = path
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise ConfigError("<command line>", flag, f"cannot create {path}: {anc} is not a directory")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".boomdyn-probe-", dir=anc))
    except OSError as exc:
        raise ConfigError(
            "<command line>", flag, f"cannot write under {anc}: {exc.strerror}"
        ) from None


def check_output_file(path, flag: str) -> None:
    """Fail before any work (one line, exit 2) if result file ``path`` cannot be written: a
    directory, socket, device or link loop there, a name too long, a folder that cannot be
    made. A FIFO, the null device or a terminal is fine (written through, never replaced:
    :func:`boomdyn.base.io.target_kind`)."""
    from boomdyn.base.io import target_kind

    _check_path_text(path, flag)
    if target_kind(path, flag) != "sink":
        check_writable_dir(Path(os.path.abspath(path)).parent, flag)


def check_free_space(path: Path, nbytes: int, flag: str, what: str) -> None:
    """Fail before any work (one line, exit 2) if the file system of ``path`` (or of its nearest
    existing ancestor) has less free space than the ``nbytes`` [B] estimated for ``what``."""
    anc = Path(path)
    while not anc.exists():
        anc = anc.parent
    st = os.statvfs(anc)
    free = st.f_bavail * st.f_frsize
    if nbytes > free:
        raise ConfigError(
            "<command line>",
            flag,
            f"{what} needs about {nbytes / 1e6:.0f} MB; only {free / 1e6:.0f} MB free under {anc}",
        )


def terminate_as_exit(signum, frame):
    """SIGTERM handler: raise SystemExit, so atomic writes clean up and finished work is kept."""
    raise SystemExit(128 + signum)
