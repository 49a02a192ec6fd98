"""Sweep throughput: cases per wall second for 1 and 2 worker processes (boomdyn sweep), on a
120-case grid of the paper's disturbances (20 s each), including process start-up and trim."""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

GRID = """name = "bench"
title = "bench"
horizon_s = 20.0
[grid]
displacement_z_m = [-0.5, -0.3, -0.1, 0.1, 0.3, 0.5]
displacement_y_m = [0.0, 0.1, 0.2, 0.3, 0.5]
velocity_x_m_s = [-0.1, 0.0, 0.1, 0.2]
"""


def main():
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "bench.toml"
        f.write_text(GRID)
        out = {}
        for w in (1, 2):
            t0 = time.perf_counter()
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "boomdyn.cli",
                    "sweep",
                    str(f),
                    "--out",
                    str(Path(d) / f"w{w}"),
                    "--workers",
                    str(w),
                ],
                check=True,
                capture_output=True,
            )
            out[w] = time.perf_counter() - t0
            n = 120
            print(
                f"workers {w}: {n} cases x 20 s in {out[w]:5.2f} s wall -> "
                f"{n / out[w]:5.1f} cases/s, {n * 20.0 / out[w]:6.0f}x real time overall"
            )
        same = (Path(d) / "w1" / "sweep.csv").read_bytes() == (
            Path(d) / "w2" / "sweep.csv"
        ).read_bytes()
        print(f"speed-up with 2 workers: {out[1] / out[2]:.2f}x; summaries byte-identical: {same}")


if __name__ == "__main__":
    main()
