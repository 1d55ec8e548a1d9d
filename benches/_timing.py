"""Timing helper shared by the Python benchmarks (run as
``python benches/<name>.py``, so this folder is on ``sys.path``)."""

from __future__ import annotations

import time

import numpy as np


def per_call_us(f, number: int, repeat: int = 7) -> tuple[float, float, float]:
    """(best wall, median wall, best CPU) µs per call over ``repeat`` runs of
    ``number`` calls. CPU time (all threads of this process) is what the
    call costs when the machine is shared."""
    wall, cpu = [], []
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(number):
            f()
        wall.append((time.perf_counter() - t0) / number * 1e6)
        cpu.append((time.process_time() - c0) / number * 1e6)
    return float(min(wall)), float(np.median(wall)), float(min(cpu))
