"""Monte Carlo throughput: samples per wall second of the built-in ``alas_validation`` campaign
(paired: two 20 s runs per sample) on 1 and 2 local worker processes and on a Dask LocalCluster of
2 worker processes, with the batch size each chose; then the overheads a cluster would add per
task, measured one at a time: Dask task dispatch (a no-op round trip), serialization of a task's
arguments (context + batch) and of its result rows, and writing one part file.

Run: ``.venv/bin/python benchmarks/bench_montecarlo.py [SAMPLES]`` (default 40).
"""

import logging
import os
import pickle
import sys
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq

from boomdyn.study.campaign import load_campaign
from boomdyn.study.montecarlo import (
    Engine,
    connect,
    execute,
    make_context,
    open_run_dir,
    read_parts,
    run_batch,
    sample_items,
    write_part,
)


def cpu_seconds() -> float:
    """User + system CPU time of this process and its reaped children [s]."""
    import resource

    a, b = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def engine_rate(ctx, make, out: Path) -> tuple:
    """(wall [s], CPU [s] of every process involved, batch size, no-op dispatch [s] or None)
    of one whole campaign on a fresh engine (its start-up and shutdown included in CPU, not in
    wall: the wall time runs from the first sample to the last)."""
    c0 = cpu_seconds()
    engine, disp = make(), None
    try:
        if engine.client is not None:  # workers started and warmed: not the run's wall time
            engine.client.run(lambda: __import__("boomdyn.study.montecarlo"))
        open_run_dir(out, ctx)
        t0 = time.perf_counter()
        size = execute(ctx, out, engine)
        wall = time.perf_counter() - t0
        if engine.client is not None:
            disp = dispatch_overhead(engine.client)
    finally:
        engine.close()
    _, done, _ = read_parts(out, ctx)
    assert len(done) == ctx.campaign.samples
    return wall, cpu_seconds() - c0, size, disp


def dispatch_overhead(client, n=200) -> float:
    """Mean wall time of a no-op task round trip on the cluster [s] (submit -> result)."""
    client.submit(int, 0, pure=False).result()
    t0 = time.perf_counter()
    futs = [client.submit(int, i, pure=False) for i in range(n)]
    client.gather(futs)
    return (time.perf_counter() - t0) / n


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 40
    c = load_campaign("alas_validation").with_samples(n)
    ctx = make_context(c)
    load = os.getloadavg()[0]
    print(
        f"alas_validation, {n} samples x 2 arms x {c.horizon:g} s; load average {load:.1f} "
        f"on {os.cpu_count()} cores (shared machine: ratios in one run matter)"
    )
    rates, engines = (
        {},
        (
            ("local, 1 worker", lambda: Engine(workers=1)),
            ("local, 2 workers", lambda: Engine(workers=2)),
            ("LocalCluster, 2 workers", lambda: connect("local", 2)),
        ),
    )
    rounds = 2  # interleaved, best wall of each: other jobs on the machine inflate single runs
    with tempfile.TemporaryDirectory() as d:
        best = {}
        for r in range(rounds):
            for label, make in engines:
                out = Path(d) / f"{label.replace(' ', '_')}-{r}"
                res = engine_rate(ctx, make, out)
                if label not in best or res[0] < best[label][0]:
                    best[label] = res
        for label, (wall, cpu, size, disp_) in best.items():
            rates[label] = n / wall
            if disp_ is not None:
                disp = disp_
            print(
                f"  {label:24s} {n / wall:6.2f} samples/s ({wall:5.1f} s wall; {cpu / n:5.2f} "
                f"CPU s per sample, start-up included; batch size {size})"
            )
        ratio = rates["local, 2 workers"] / rates["local, 1 worker"]
        print(f"  speed-up 2 vs 1 local workers: {ratio:.2f}")
        items = sample_items(c, list(range(min(n, 8))))
        t0 = time.perf_counter()
        rows = run_batch(ctx, items)[:2]
        per_sample = (time.perf_counter() - t0) / len(items)
        t0 = time.perf_counter()
        table, _, _ = read_parts(Path(d) / "local,_2_workers-0", ctx)
        with open(Path(d) / "cases.parquet", "wb") as fh:
            pq.write_table(table, fh)
        assemble = time.perf_counter() - t0
        nparts = len(list((Path(d) / "local,_2_workers-0" / "parts").glob("part-*")))
        blob = pickle.dumps((ctx, items[:1]))
        t0 = time.perf_counter()
        for _ in range(100):
            pickle.loads(pickle.dumps((ctx, items[:1])))
        ser_args = (time.perf_counter() - t0) / 100
        rblob = pickle.dumps(rows)
        t0 = time.perf_counter()
        for _ in range(20):
            write_part(Path(d) / "p.parquet", ctx, rows)
        part = (time.perf_counter() - t0) / 20
        print(f"  one sample (2 runs) in-process, mean of {len(items)}: {per_sample * 1e3:8.1f} ms")
        print(f"  read {nparts} parts + write cases.parquet: {assemble * 1e3:8.1f} ms")
        print(f"  Dask no-op task round trip:          {disp * 1e3:8.2f} ms")
        print(
            f"  task arguments (context + 1 sample): {len(blob) / 1e3:8.1f} kB, pickle+unpickle "
            f"{ser_args * 1e3:.2f} ms"
        )
        print(f"  result rows of 1 sample:             {len(rblob) / 1e3:8.1f} kB")
        print(f"  write one part file (1 sample):      {part * 1e3:8.2f} ms")


if __name__ == "__main__":
    logging.getLogger("distributed").setLevel(logging.ERROR)
    main()
