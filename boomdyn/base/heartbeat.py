"""A line on stderr now and then while a long step runs, so that nobody waits on silence."""

from __future__ import annotations

import contextlib
import sys
import threading
import time


@contextlib.contextmanager
def heartbeat(what: str, expect: str, every: float = 30.0, after: float = 0.0, when=None):
    """Say on stderr that ``what`` runs (``expect``: how long it usually takes), then every
    ``every`` [s] how long it has run, until the block ends. ``after`` [s]: the first line only
    once the block has run that long; ``when`` (a callable): each line only while ``when()``
    holds."""
    done = threading.Event()
    t0 = time.monotonic()
    said = []

    def line():
        if when is not None and not when():
            return
        if said:
            print(f"  ... {what}: {time.monotonic() - t0:.0f} s", file=sys.stderr, flush=True)
        else:
            print(f"{what} ({expect}) ...", file=sys.stderr, flush=True)
            said.append(True)

    def beat():
        if after > 0.0:
            if done.wait(after):
                return
            line()
        while not done.wait(every):
            line()

    if after <= 0.0:
        line()
    t = threading.Thread(target=beat, daemon=True)
    t.start()
    try:
        yield
    finally:
        done.set()
        t.join()
