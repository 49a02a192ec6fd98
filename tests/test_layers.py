"""The package layers: imports run only downward, read from the source (ast), not from a list
kept by hand beside the code."""

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: bottom to top; a module may import its own layer and the layers below it
LAYERS = (
    ("boomdyn.base", "boomdyn.data"),
    "boomdyn.numerics",
    "aero",
    "boomdyn.dynamics",
    "boomdyn.sim",
    "boomdyn.analysis",
    "boomdyn.control",
    "viewer",  # the optional meshcat front end: above the core, which never imports it
    "boomdyn.study",
    "boomdyn.cli",
)


def layer_of(module: str) -> int | None:
    for i, names in enumerate(LAYERS):
        for name in (names,) if isinstance(names, str) else names:
            if module == name or module.startswith(name + "."):
                return i
    return None


def module_name(path: pathlib.Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: pathlib.Path, me: str | None = None):
    """(imported module, line) for every import in the file, function-level imports included
    (``me``: the file's module name, if it is not where it would be in the tree)."""
    tree = ast.parse(path.read_text())
    me = me or module_name(path)
    pkg = me if path.name == "__init__.py" else me.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            yield mod, node.lineno
        elif isinstance(node, ast.Call) and getattr(node.func, "id", "") == "import_module":
            arg = node.args[0] if node.args else None
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                yield arg.value, node.lineno


def source_files():
    for top in ("boomdyn", "aero", "viewer"):
        yield from sorted((ROOT / top).rglob("*.py"))


def test_imports_only_downward():
    bad = []
    for path in source_files():
        me = module_name(path)
        if me == "boomdyn":  # the lazy public namespace re-exports from every layer
            continue
        mine = layer_of(me)
        assert mine is not None, f"{me} is in no layer"
        for mod, line in imports_of(path):
            theirs = layer_of(mod)
            if theirs is not None and theirs > mine:
                bad.append(f"{path.relative_to(ROOT)}:{line}: {me} imports {mod} (upward)")
    assert not bad, "\n".join(bad)


def test_layer_check_catches_an_upward_import(tmp_path):
    """The check itself can fail: a dynamics module importing the study layer, or a simulator
    module importing the viewer, is flagged (the probe files live under tmp_path: no test
    writes into the source tree)."""
    for me, text, theirs in (
        (
            "boomdyn.dynamics._probe",
            "from boomdyn.study.runner import run_case\n",
            "boomdyn.study.runner",
        ),
        ("boomdyn.sim._probe", "def f():\n    from viewer.live import LiveView\n", "viewer.live"),
    ):
        f = tmp_path / "_probe.py"
        f.write_text(text)
        found = [m for m, _ in imports_of(f, me)]
        assert found == [theirs]
        assert layer_of(found[0]) > layer_of(me)


#: the longest function the project's standards allow [lines, def to last line]
MAX_FUNCTION_LINES = 120


def long_functions(path: pathlib.Path, limit: int = MAX_FUNCTION_LINES):
    """(name, first line, length) of every function or method in the file longer than limit."""
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            n = node.end_lineno - node.lineno + 1
            if n > limit:
                yield node.name, node.lineno, n


def test_no_function_longer_than_120_lines():
    bad = [
        f"{path.relative_to(ROOT)}:{line}: {name} has {n} lines (> {MAX_FUNCTION_LINES})"
        for path in source_files()
        for name, line, n in long_functions(path)
    ]
    assert not bad, "\n".join(bad)


def test_function_length_check_can_fail(tmp_path):
    """The check itself flags a long function (and nested ones are counted on their own)."""
    body = "\n".join(f"    x{i} = {i}" for i in range(130))
    f = tmp_path / "long.py"
    f.write_text(f"def short():\n    return 1\n\n\ndef long():\n{body}\n")
    assert [(name, n) for name, _, n in long_functions(f)] == [("long", 131)]
