"""Pinocchio's C++ algorithms for compiled callers: the extension ``boomdyn.base._pinshim``.

boomdyn's compiled loops (:mod:`boomdyn.sim.engine`) are numba kernels; numba cannot
call Pinocchio's Python bindings, so this small extension (``pinshim.cpp``) offers
``forwardKinematics``, ``aba``, ``computeMinverse`` and ``rnea`` as C functions (``bd_fk``,
``bd_aba``, ``bd_minv``, ``bd_rnea``) on the very Model, Data and external forces the Python
side holds: the same library code as ``pin.aba`` & co., the same bits.

It is an optional extension module, compiled by ``pip install`` (``setup.py``) against the
Pinocchio wheel the runtime pins. Where it was not built (no C++ compiler at install time), or
was built for another Pinocchio than the one imported here (its ``pinocchio_version``), it is
not used: :func:`available` is False, :func:`why_missing` says why in one line, and the
simulator runs on Pinocchio's Python bindings (slower).
"""

from __future__ import annotations

import sys

MODULE = "boomdyn.base._pinshim"
NOTE = "boomdyn: {}; the simulator runs on Pinocchio's Python bindings (slower)"

_LOADED: list = []  # [the extension module, or None] once looked for
_REASON: list = []  # [why it is None]
_NOTED: list = []  # [True] once note_missing_once has printed


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return (lines[0] if lines else type(exc).__name__)[:300]


def _load():
    """(the extension, None) or (None, why not: one phrase)."""
    import importlib
    import importlib.util

    try:
        found = importlib.util.find_spec(MODULE) is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        return None, "the Pinocchio extension was not built when boomdyn was installed"
    try:
        import pinocchio  # its libraries first: the extension finds them loaded (same sonames)

        running = str(pinocchio.__version__)
    except Exception as exc:  # no Pinocchio at all: nothing could use the extension
        return None, f"Pinocchio does not import ({_first_line(exc)})"
    try:
        mod = importlib.import_module(MODULE)
    except Exception as exc:  # ImportError, OSError: a module the dynamic loader refuses
        return None, f"the Pinocchio extension does not load ({_first_line(exc)})"
    built = getattr(mod, "pinocchio_version", None)
    if built != running:
        return None, (
            f"the Pinocchio extension was built for Pinocchio {built}, not {running} "
            "(reinstall boomdyn to rebuild it)"
        )
    return mod, None


def load():
    """The extension module, or None (not built, does not load, built for another Pinocchio:
    :func:`why_missing`). Looked for once per process."""
    if not _LOADED:
        mod, why = _load()
        _LOADED.append(mod)
        _REASON.append(why)
    return _LOADED[0]


def available() -> bool:
    """Whether the extension is there for this process's Pinocchio."""
    return load() is not None


def why_missing() -> str | None:
    """Why the extension is not used, in one phrase (None when it is)."""
    if load() is not None:
        return None
    return (_REASON[0] if _REASON else None) or "the Pinocchio extension is turned off"


def note_missing_once() -> bool:
    """Print :func:`why_missing` as one line on stderr, once per process, when the extension
    is not used (for the place that would have used it); True if it printed now."""
    why = why_missing()
    if why is None or _NOTED:
        return False
    _NOTED.append(True)
    print(NOTE.format(why), file=sys.stderr)
    return True


def bind(model, data, fext) -> tuple:
    """(context, its address): the context of the C functions on ``model``, ``data`` and
    ``fext`` (pin.Model, pin.Data, pin.StdVec_Force with one force per joint), a capsule that
    keeps the three alive and frees itself with its last reference; the C functions take its
    address (an int: valid while the capsule lives). RuntimeError without the extension."""
    mod = load()
    if mod is None:
        raise RuntimeError(f"the Pinocchio extension is not built or not usable: {why_missing()}")
    ctx = mod.bind(model, data, fext)
    return ctx, mod.address(ctx)


def register_for_jit() -> None:
    """Make the extension's C functions (``bd_*``) resolvable by numba's JIT, for the kernels
    that call them as external functions. RuntimeError without the extension."""
    mod = load()
    if mod is None:
        raise RuntimeError(f"the Pinocchio extension is not built or not usable: {why_missing()}")
    import llvmlite.binding as llvm

    llvm.load_library_permanently(mod.__file__)
