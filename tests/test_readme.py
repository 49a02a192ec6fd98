"""The README's commands work as written (issue 12): its ```sh blocks, in order, in one bash
session with ``set -e``, then its ```python block.

- ``test_readme_commands_in_a_fresh_clone`` (slow, ``make test-slow``): ``git clone`` of this
  repository's HEAD, then the blocks exactly as written, starting with ``make demo`` and
  ``. .venv/bin/activate``.
- ``test_readme_commands_fast``: the same blocks in a temporary folder against this checkout's
  installed boomdyn (its ``bin`` first on PATH instead of ``make demo`` and the activation).

Lines that are not run, and why (both tests):
- ``make test``, ``make test-slow``, ``make bench``: they run this test suite and the benchmarks;
- ``boomdyn view FILE`` without ``--html`` serves the replay until Ctrl-C for a browser: it is run
  with ``--hold 0.1`` added (the server starts, serves 0.1 s and stops); ``boomdyn run ... --view
  --hold`` (until Ctrl-C) runs with ``--hold 0.1``;
- the Dask cluster lines (``dask scheduler``, ``dask worker``, ``--scheduler tcp://HEAD:...``) need
  a cluster of machines (tests/test_montecarlo.py runs the same code on a real LocalCluster);
- fast variant only: ``boomdyn montecarlo ... --samples N`` runs with ``--samples 4`` (the full
  200-sample campaign takes a minute or two; the slow test runs it as written).
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOT_RUN = ("make test", "make test-slow", "make bench")
CLUSTER = ("dask scheduler", "dask worker")


def readme_blocks(lang: str, text: str | None = None) -> list[str]:
    """The README's fenced code blocks of language ``lang``, in order."""
    text = text if text is not None else (ROOT / "README.md").read_text()
    return re.findall(rf"^```{lang}\n(.*?)^```", text, flags=re.M | re.S)


def _adapt(line: str, fast: bool) -> str:
    cmd = line.split("#")[0].strip()
    if any(cmd == n or cmd.startswith(n + " ") for n in NOT_RUN):
        return f"# not run here (runs the tests/benchmarks): {line}"
    if fast and (cmd.startswith("make demo") or cmd.startswith(". .venv/bin/activate")):
        return f"# fast variant, this checkout's boomdyn is on PATH: {line}"
    if cmd.startswith(CLUSTER) or "--scheduler tcp://" in cmd:
        return f"# not run here (needs a cluster of machines): {line}"
    if fast and cmd.startswith("boomdyn montecarlo "):
        return re.sub(r"--samples \d+", "--samples 4", cmd)
    if cmd.startswith("boomdyn view ") and "--html" not in cmd:
        return f"{cmd} --hold 0.1"
    if cmd.startswith("boomdyn run ") and re.search(r"--hold(?!\s+\d)", cmd):
        return re.sub(r"--hold(?!\s+\d)", "--hold 0.1", cmd)  # until Ctrl-C: 0.1 s here
    return line


def readme_script(fast: bool) -> str:
    """The README's sh blocks as one bash script (heredoc bodies untouched)."""
    out = ["set -euo pipefail", "set -x"]
    for block in readme_blocks("sh"):
        heredoc = None
        for line in block.splitlines():
            if heredoc is not None:
                out.append(line)
                if line.strip() == heredoc:
                    heredoc = None
                continue
            m = re.search(r"<<-?\s*'?(\w+)'?", line)
            heredoc = m.group(1) if m else None
            out.append(_adapt(line, fast))
    return "\n".join(out) + "\n"


def test_readme_has_the_commands_a_newcomer_types():
    script = readme_script(fast=False)
    for needed in ("make demo", ". .venv/bin/activate", "boomdyn run", "boomdyn view", "sweep"):
        assert needed in script, needed
    assert len(readme_blocks("python")) >= 1


def _run_readme(cwd: Path, env: dict, fast: bool, timeout: float, python: str):
    script = cwd / "readme.sh"
    script.write_text(readme_script(fast))
    out = subprocess.run(
        ["bash", str(script)], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    assert out.returncode == 0, f"README commands failed:\n{out.stderr[-4000:]}"
    assert "Traceback" not in out.stderr, out.stderr[-4000:]
    stdout = []
    for k, block in enumerate(readme_blocks("python")):
        ex = cwd / f"readme_example_{k}.py"
        ex.write_text(block)
        py = subprocess.run(
            [python, str(ex)],
            cwd=cwd,
            env=dict(env, MPLBACKEND="svg"),  # a backend of the user's: the example must keep it
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        assert py.returncode == 0, f"README python block {k}:\n{py.stderr[-4000:]}"
        stdout.append(py.stdout)
    py.stdout = "".join(stdout)
    return out, py


def _check_outputs(cwd: Path, out, py):
    assert (cwd / "out" / "fig5b" / "down_0.5.csv").is_file()
    assert (cwd / "out" / "my" / "summary.json").is_file()
    assert (cwd / "out" / "vertical_alas" / "sweep.csv").is_file()
    page = (cwd / "out" / "run.html").read_text()
    assert "<title>boomdyn: fig5b/down_0.5</title>" in page
    assert "usage: boomdyn" in out.stdout  # boomdyn --help
    # the example's numbers, said in the README's prose
    assert "trim: theta 33.53 deg, theta_t 31.47 deg, l 0.907 m" in py.stdout, py.stdout
    assert "nozzle load [0. 0. 0.] N, F12x 1135 N" in py.stdout, py.stdout
    assert re.search(r"0\.5 m down: nozzle load \[2402\.\s+0\.\s+3404\.\] N", py.stdout), py.stdout


def _fast_env():
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.pop("VIRTUAL_ENV", None)
    return env


def test_readme_commands_fast(tmp_path):
    """Every README command against this checkout (about 60-90 s on one core: trim, modes, check,
    four runs, a 20-case sweep, three views)."""
    pytest.importorskip("meshcat")
    out, py = _run_readme(tmp_path, _fast_env(), fast=True, timeout=900, python=sys.executable)
    assert "fast variant" in readme_script(fast=True)
    _check_outputs(tmp_path, out, py)


@pytest.mark.slow
def test_readme_commands_in_a_fresh_clone(tmp_path):
    """``git clone`` (HEAD: commit first), ``make demo``, then the README as written."""
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    clone = tmp_path / "boomdyn"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True, timeout=300)
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")}
    venv_bin = str(Path(sys.executable).parent)
    env["PATH"] = os.pathsep.join(p for p in env["PATH"].split(os.pathsep) if p != venv_bin)
    python = str(clone / ".venv" / "bin" / "python")
    out, py = _run_readme(clone, env, fast=False, timeout=3600, python=python)
    _check_outputs(clone, out, py)
    assert (clone / "out" / "report.md").is_file()  # make demo's study
    installed = subprocess.run(
        [python, "-m", "pip", "list"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.lower()
    assert "meshcat" in installed
    for test_only in ("pytest", "ruff", "mujoco", "pybullet"):  # make demo: runtime + viewer
        assert re.search(rf"^{test_only}\s", installed, re.M) is None, test_only


# -- Markdown structure (issue 24) ----------------------------------------------------------------
# README line ~103 had text after a closing fence ("``` Every parameter ..."): CommonMark does not
# close a fence there, so GitHub rendered the next ~40 lines, "## Sweeps" included, as code.

FENCE = re.compile(r"^(?P<indent> {0,3})(?P<fence>`{3,}|~{3,})(?P<rest>.*)$")
ATX = re.compile(r"^ {0,3}(#{1,6})(?:[ \t]+|$)")


def markdown_problems(text: str) -> list[str]:
    """The Markdown structure faults of ``text``, CommonMark's fence rules (one string each).

    A fence opens with 3 or more backticks or tildes (indented 0-3 spaces, or inside a list
    item), then an optional info string (no backtick in a backtick fence's). It closes only on a
    line of the same character, at least as many of them, and nothing but spaces or tabs after
    them; any other line is the block's content. Reported: a line inside a block that starts
    like a closing fence but has more on it (GitHub shows the rest of the file as code), a block
    that is never closed, and a line inside a block that reads as a heading (``##``..., or
    ``#`` in a block without a language); also a heading in the text without a space after its
    ``#`` marks (``##Title`` is a paragraph).
    """
    problems, fence = [], None  # fence: (char, length, line number) of the open block
    lang = ""
    for n, line in enumerate(text.splitlines(), 1):
        body = line.lstrip(" ")
        if line.startswith("    ") and fence is None:
            # indented 4+: an indented code block, or a fence inside a list item
            m = FENCE.match(body)
        else:
            m = FENCE.match(line)
        if fence is None:
            if m is None:
                if re.match(r"^ {0,3}#{1,6}[^#\s]", line):
                    problems.append(f"line {n}: '{line[:40]}' needs a space after the #")
                continue
            char, rest = m["fence"][0], m["rest"]
            if char == "`" and "`" in rest:
                continue  # inline code spanning the line, not a fence
            fence, lang = (char, len(m["fence"]), n), rest.strip().split(" ")[0]
            continue
        char, length, start = fence
        if m is not None and m["fence"][0] == char and len(m["fence"]) >= length:
            if m["rest"].strip(" \t") == "":
                fence = None  # a closing fence
                continue
            problems.append(
                f"line {n}: '{line[:40]}' does not close the block of line {start} (text after "
                "the fence): the rest renders as code"
            )
        if re.match(r"^ {0,3}#{2,6}[ \t]", line) or (lang == "" and ATX.match(line)):
            problems.append(
                f"line {n}: heading '{line[:40]}' inside the code block of line {start}"
            )
    if fence is not None:
        problems.append(f"the code block of line {fence[2]} is never closed")
    return problems


def markdown_headings(text: str) -> list[str]:
    """The ATX headings of ``text`` outside code blocks (as rendered), in order."""
    out, fence = [], None
    for line in text.splitlines():
        m = FENCE.match(line.lstrip(" ") if line.startswith("    ") else line)
        if fence is None and m is not None and not (m["fence"][0] == "`" and "`" in m["rest"]):
            fence = (m["fence"][0], len(m["fence"]))
        elif fence is not None:
            if (
                m is not None
                and m["fence"][0] == fence[0]
                and len(m["fence"]) >= fence[1]
                and m["rest"].strip(" \t") == ""
            ):
                fence = None
        elif ATX.match(line):
            out.append(line.strip())
    return out


MARKDOWN_FILES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


@pytest.mark.parametrize("doc", MARKDOWN_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_markdown_fences_balanced_and_headings_outside_code(doc):
    text = doc.read_text()
    assert markdown_problems(text) == [], doc
    # every line that starts a heading is rendered as one (none is swallowed by a code block)
    fenced_hashes = [ln.strip() for ln in text.splitlines() if re.match(r"^#{2,6} ", ln)]
    assert [h for h in markdown_headings(text) if h.startswith("##")] == fenced_hashes


def test_readme_sections_render_as_headings():
    heads = markdown_headings((ROOT / "README.md").read_text())
    for want in ("## The paper's study", "## Sweeps: thousands of cases", "## Reliability"):
        assert any(h.startswith(want) for h in heads), (want, heads)


@pytest.mark.parametrize(
    "text,problem",
    [
        ("```sh\nls\n``` Every file is checked\n\n## Next\n", "does not close"),  # the README's
        ("~~~toml\na = 1\n~~~ trailing\n~~~\n", "does not close"),
        ("```\ncode\n", "never closed"),
        ("````md\n```\n## inner\n```\n````\n", "heading"),  # a shorter fence does not close
        ("```python\nx = 1\n```python\n", "never closed"),  # a closing fence has no info string
        ("~~~\n```\n~~~\n##Title\n", "space after"),
        ("```\n# a title\n```\n", "heading"),
    ],
)
def test_markdown_checker_finds_the_faults(text, problem):
    problems = markdown_problems(text)
    assert any(problem in p for p in problems), problems


@pytest.mark.parametrize(
    "text",
    [
        "```sh\nls   # a comment\n```\n\nText.\n## Heading\n",
        "~~~ toml\n[a]\n~~~   \n",  # info string with a space, closing fence with spaces
        "````\n```\nnot a close\n```\n````\n",
        "- item\n\n  ```sh\n  ls\n  ```\n",  # inside a list item
        "```python\n# a comment in code\n```\n",
        "Inline ``` `code` ``` is not a fence.\n",
    ],
)
def test_markdown_checker_accepts_valid_structure(text):
    assert markdown_problems(text) == []


def test_markdown_agrees_with_a_commonmark_parser():
    """Where markdown-it-py (a CommonMark implementation) is installed: its headings are ours."""
    markdown_it = pytest.importorskip("markdown_it")
    for doc in MARKDOWN_FILES:
        text = doc.read_text()
        tokens = markdown_it.MarkdownIt("commonmark").parse(text)
        theirs = [tokens[k + 1].content for k, t in enumerate(tokens) if t.type == "heading_open"]
        ours = [re.sub(r"^#+\s*", "", h).rstrip("# ").strip() for h in markdown_headings(text)]
        assert ours == theirs, doc


def test_readme_states_prerequisites_and_honest_build_times():
    """A newcomer's ``make demo`` was silent for many minutes and the README said ~20 s and
    ~100 s for builds that take ~8 and ~6 min on two cores: the README states what is needed
    (the Python of pyproject.toml, a compiler, memory, disk) and the measured durations."""
    import tomllib

    text = " ".join((ROOT / "README.md").read_text().split())
    py = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["requires-python"]
    assert f"Python {py.lstrip('>=')}" in text, py
    for needed in ("compiler", "GB of disk", "GB of memory", "17.5 minutes", "2-core"):
        assert needed in text, needed
    assert "about 20 s, needs a C compiler" not in text and "about 100 s of g++" not in text
