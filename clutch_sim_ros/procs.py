"""Child-process shutdown shared by `clutch-sim hil`, the benchmarks and the node tests."""
from __future__ import annotations

import signal
import subprocess
import time
from typing import Iterable

__all__ = ["stop_processes"]

DEFAULT_ESCALATION = ((signal.SIGINT, 5.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0))


def stop_processes(procs: Iterable[subprocess.Popen],
                   escalation: tuple[tuple[int, float], ...] = DEFAULT_ESCALATION) -> None:
    """SIGINT, then SIGTERM, then SIGKILL (each with a grace period): no child outlives its parent."""
    procs = list(procs)
    for sig, wait in escalation:
        alive = [p for p in procs if p.poll() is None]
        if not alive:
            return
        for p in alive:
            try:
                p.send_signal(sig)
            except ProcessLookupError:
                pass
        t_end = time.monotonic() + wait
        for p in alive:
            try:
                p.wait(max(t_end - time.monotonic(), 0.01))
            except subprocess.TimeoutExpired:
                pass
