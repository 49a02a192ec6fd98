"""Peak memory of a 600 s run (trim + 0.1 m down, aero and switching on, no disconnect envelope so
that the run lasts the whole 600 s), measured as the child process's maximum resident set size,
beside the same process doing only the imports and the trim. At the end it splits the resident
memory into private (anonymous) pages and pages mapped from files (shared libraries).

Run: ``.venv/bin/python benchmarks/bench_memory.py`` (part of ``make bench``).
"""

import resource
import subprocess
import sys

CHILD = """
import sys, time
from boomdyn.system import System
from boomdyn.trim import trim
from boomdyn.disturbance import disturbed_state
from boomdyn.simulate import simulate, SimOptions
s = System.build(); tr = trim(s)
y0 = disturbed_state(s.model.geometry, tr.q, dp_T=(0.0, 0.0, 0.1))
if sys.argv[1] == "run":
    t0 = time.perf_counter()
    r = simulate(s.plant, y0, 600.0, inputs=tr.inputs, options=SimOptions(output_dt=0.02))
    print(f"{r.status}: {r.t[-1]:.0f} s simulated in {time.perf_counter() - t0:.1f} s, "
          f"{len(r.t)} samples, {len(r.switches())} switches")
status = dict(line.split(":", 1) for line in open("/proc/self/status") if ":" in line)
llvm, path = 0, ""
for line in open("/proc/self/smaps"):
    parts = line.split()
    if "-" in parts[0] and len(parts) >= 5:  # a mapping's header line
        path = parts[5] if len(parts) > 5 else ""
    elif parts[0] == "Rss:" and path.endswith("libllvmlite.so"):
        llvm += int(parts[1])
mb = lambda kb: kb / 1024.0
print("MEM", mb(int(status["RssAnon"].split()[0])), mb(int(status["RssFile"].split()[0])), mb(llvm))
"""


def child_peak_mb(mode):
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    out = subprocess.run(
        [sys.executable, "-c", CHILD, mode], capture_output=True, text=True, check=True
    )
    after = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    lines = out.stdout.strip().splitlines()
    anon, file, llvm = (float(x) for x in lines[-1].split()[1:])
    return max(after, before) / 1024.0, anon, file, llvm, " ".join(lines[:-1])


def main():
    base, *_ = child_peak_mb("imports")
    peak, anon, file, llvm, msg = child_peak_mb("run")
    print(f"imports + trim only       : {base:7.1f} MB peak RSS")
    print(f"600 s run                 : {peak:7.1f} MB peak RSS  ({msg})   bar: <= 300 MB")
    print(f"the run itself adds about : {peak - base:7.1f} MB")
    print(
        f"at the end of the run     : {anon:7.1f} MB anonymous (private) + {file:.1f} MB of "
        f"pages mapped from files, {llvm:.1f} MB of them numba's libllvmlite.so (how much of "
        "that file is mapped depends on the page cache; the pages are shared between workers)"
    )


if __name__ == "__main__":
    main()
