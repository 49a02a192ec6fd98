"""A line on stderr now and then while a long step runs, so that nobody waits on silence."""

from __future__ import annotations

import contextlib
import sys
import threading
import time


@contextlib.contextmanager
def heartbeat(what: str, expect: str, every: float = 30.0):
    """Say on stderr that ``what`` starts (``expect``: how long it usually takes), then every
    ``every`` [s] how long it has run, until the block ends."""
    print(f"{what} ({expect}) ...", file=sys.stderr, flush=True)
    t0 = time.monotonic()
    done = threading.Event()

    def beat():
        while not done.wait(every):
            print(f"  ... {what}: {time.monotonic() - t0:.0f} s", file=sys.stderr, flush=True)

    t = threading.Thread(target=beat, daemon=True)
    t.start()
    try:
        yield
    finally:
        done.set()
        t.join()
