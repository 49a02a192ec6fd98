"""A meshcat server owned by this process: loopback only, stopped by its own process handle."""

from __future__ import annotations

import ctypes
import os
import re
import signal
import subprocess
import sys

import meshcat


def _die_with_parent():  # Linux: the server gets SIGTERM if its parent dies, even by SIGKILL
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


class OwnedViewer:
    """Starts meshcat's server (ZeroMQ and web both on 127.0.0.1), connects a Visualizer to it,
    prints the URL, and stops the server on ``close()`` (also on Ctrl-C and SIGTERM when used as a
    context manager)."""

    def __init__(self, quiet=False):
        self.proc = subprocess.Popen(
            [sys.executable, "-u", "-m", "viewer._loopback_server"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            preexec_fn=_die_with_parent if os.name == "posix" else None,
        )
        zmq_url = web_url = None
        while zmq_url is None or web_url is None:
            line = self.proc.stdout.readline().decode()
            if not line:
                self.close()
                raise RuntimeError("the meshcat server exited before it started")
            if m := re.match(r"zmq_url=(\S+)", line):
                zmq_url = m.group(1)
            if m := re.match(r"web_url=(\S+)", line):
                web_url = m.group(1)
        self.vis = meshcat.Visualizer(zmq_url=zmq_url)
        self.url = web_url
        if not quiet:
            print(
                f"meshcat viewer: {self.url} (server pid {self.proc.pid}, 127.0.0.1 only)",
                flush=True,
            )

    def close(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        self.proc = None

    def __enter__(self):
        self._old_term = signal.signal(signal.SIGTERM, lambda s, f: sys.exit(128 + s))
        # a background job may have inherited SIGINT ignored: Ctrl-C must still stop us
        self._old_int = signal.signal(signal.SIGINT, signal.default_int_handler)
        return self

    def __exit__(self, *exc):
        self.close()
        signal.signal(signal.SIGTERM, self._old_term)
        signal.signal(signal.SIGINT, self._old_int)
        return False
