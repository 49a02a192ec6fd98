"""The one compiled part of boomdyn: the optional extension ``boomdyn.base._pinshim``.

``boomdyn/base/pinshim.cpp`` exposes Pinocchio's ``forwardKinematics``, ``aba``,
``computeMinverse`` and ``rnea`` as C functions for the compiled loops of
``boomdyn.sim.engine``. It is compiled here, by the build backend during ``pip install``,
against the Pinocchio wheel of the build environment (``[build-system] requires`` in
pyproject.toml: its headers and ``libpinocchio_default`` in ``cmeel.prefix``, Eigen's headers
from cmeel-eigen, boost.python's from cmeel-boost), with the definitions Pinocchio's CMake
targets give their users. The runtime dependency pins the same Pinocchio, so the extension links
the library ``pin.aba`` runs.

Where it cannot be built (no C++ compiler, no headers) one warning line says so and boomdyn
installs without it: the simulator then runs on Pinocchio's Python bindings (slower).
Everything else about the package is in pyproject.toml.
"""

import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

#: the definitions of Pinocchio's CMake targets (pinocchioTargets.cmake): use the explicit
#: template instantiations of libpinocchio_default (the code pin.aba runs)
DEFINES = [
    ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", None),
    ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
    ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
    ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
]
NAME = "boomdyn.base._pinshim"
SKIPPED = "boomdyn: the Pinocchio extension was not built ({}); boomdyn runs without it (slower)"


def _prefix():
    """The ``cmeel.prefix`` of the build environment holding Pinocchio's headers, or None."""
    for entry in sys.path:
        p = Path(entry or ".") / "cmeel.prefix"
        if (p / "include" / "pinocchio").is_dir():
            return p.resolve()
    return None


def _missing(prefix) -> str | None:
    """Why the extension cannot be compiled against ``prefix`` (one phrase), or None."""
    if prefix is None:
        return "no Pinocchio headers (cmeel.prefix) in the build environment"
    py = f"{sys.version_info[0]}{sys.version_info[1]}"
    need = {
        "Eigen's headers (cmeel-eigen)": prefix / "include" / "eigen3" / "Eigen" / "Core",
        "boost.python's headers (cmeel-boost)": prefix / "include" / "boost" / "python.hpp",
        "libpinocchio_default": prefix / "lib" / "libpinocchio_default.so",
        f"libboost_python{py}": prefix / "lib" / f"libboost_python{py}.so",
    }
    lost = [what for what, path in need.items() if not path.exists()]
    return f"no {', no '.join(lost)} in {prefix}" if lost else None


class OptionalBuildExt(build_ext):
    """``build_ext`` that turns any failure of the extension's build (no compiler, no headers, a
    compile or link error) into one warning line and leaves the extension out."""

    def run(self):
        try:
            super().run()
        except Exception as exc:  # e.g. no compiler known for this platform
            self._skip(exc)

    def build_extension(self, ext):
        prefix = _prefix()
        why = _missing(prefix)
        if why is not None:
            self._skip(why)
            return
        py = f"{sys.version_info[0]}{sys.version_info[1]}"
        include = prefix / "include"
        ext.include_dirs = [str(include), str(include / "eigen3")]
        ext.library_dirs = [str(prefix / "lib")]
        ext.libraries = ["pinocchio_default", f"boost_python{py}"]
        ext.define_macros = list(DEFINES)
        # another Pinocchio (its version header, its library) builds the extension again
        ext.depends = [
            str(include / "pinocchio" / "config.hpp"),
            str(prefix / "lib" / "libpinocchio_default.so"),
        ]
        # -O2 and no debug information after Python's own CFLAGS (-g -O3): a third of the
        # compile's time and memory, and a 1 MB module instead of 30 MB
        ext.extra_compile_args = ["-std=c++17", "-O2", "-g0"]
        # the libraries of the pin wheel beside boomdyn in site-packages; an editable install
        # finds them because boomdyn.base.native imports pinocchio first (same sonames)
        ext.extra_link_args = ["-Wl,-rpath,$ORIGIN/../../cmeel.prefix/lib"]
        print(f"boomdyn: compiling {NAME} against {prefix} (1-3 min)", file=sys.stderr)
        try:
            super().build_extension(ext)
        except Exception as exc:
            self._skip(exc)

    def _skip(self, why):
        if isinstance(why, BaseException):
            why = _reason(why)
        print(SKIPPED.format(why), file=sys.stderr)


def _reason(exc: BaseException) -> str:
    """One phrase for a failed build: the compiler or linker that failed or is missing, else
    the exception's first line."""
    import subprocess

    inner = exc.args[0] if exc.args and isinstance(exc.args[0], BaseException) else exc
    if isinstance(inner, subprocess.CalledProcessError):
        cmd = inner.cmd if isinstance(inner.cmd, (list, tuple)) else str(inner.cmd).split()
        tool = Path(str(cmd[0])).name if cmd else "the compiler"
        return f"{tool} failed with exit status {inner.returncode}"
    if isinstance(inner, FileNotFoundError):
        return f"no compiler: {inner.filename or inner} not found"
    lines = str(inner).strip().splitlines()
    return (lines[0] if lines else type(inner).__name__)[:300]


setup(
    ext_modules=[
        Extension(NAME, ["boomdyn/base/pinshim.cpp"], language="c++", optional=True),
    ],
    cmdclass={"build_ext": OptionalBuildExt},
)
