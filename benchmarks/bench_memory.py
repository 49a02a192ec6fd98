"""Peak memory of a 600 s run (trim + 0.1 m down, aero and switching on, no disconnect envelope so
that the run lasts the whole 600 s), measured as the child process's maximum resident set size,
beside the same process doing only the imports and the trim.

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
print("ANON", int(status["RssAnon"].split()[0]) / 1024.0)
"""


def child_peak_mb(mode):
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    out = subprocess.run(
        [sys.executable, "-c", CHILD, mode], capture_output=True, text=True, check=True
    )
    after = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    lines = out.stdout.strip().splitlines()
    anon = float(lines[-1].split()[1])
    return max(after, before) / 1024.0, anon, " ".join(lines[:-1])


def main():
    base, base_anon, _ = child_peak_mb("imports")
    peak, anon, msg = child_peak_mb("run")
    print(f"imports + trim only       : {base:7.1f} MB peak RSS, {base_anon:6.1f} MB anonymous")
    print(f"600 s run                 : {peak:7.1f} MB peak RSS  ({msg})")
    print(f"the run itself adds about : {peak - base:7.1f} MB")
    print(
        f"anonymous (private) memory at the end of the 600 s run: {anon:.1f} MB; the rest of "
        "the RSS is shared library pages mapped from files (libllvmlite alone maps 35-93 MB "
        "of the same file depending on the page cache), the same for every worker"
    )


if __name__ == "__main__":
    main()
