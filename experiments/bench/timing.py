"""How ``redres bench`` times: batches of every benchmark over the same inputs,
interleaved over rounds, so that the machine's noise hits them alike; each figure is
{median, p10, p90} over the batches, in microseconds per call."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

__all__ = ["interleaved", "interleaved_samples", "sample_stats"]

#: A benchmark: called with the index of its input, it returns the number of calls it
#: stands for (an int: e.g. a simulation's ticks) or anything else (one call).
Benchmark = Callable[[int], object]


def sample_stats(samples) -> dict:
    a = np.asarray(samples, dtype=float)
    return {
        "median": float(np.median(a)),
        "p10": float(np.percentile(a, 10)),
        "p90": float(np.percentile(a, 90)),
        "samples": int(a.size),
    }


def interleaved_samples(
    benchmarks: dict[str, Benchmark], count: int, rounds: int, alternate: bool = False
) -> tuple[dict[str, list[float]], dict[str, list[float]]]:
    """Per benchmark, the per-call microseconds of each batch of ``count`` inputs, in wall
    time and in this process's CPU time (``time.process_time``: what other processes of a
    shared machine take is not counted), batches of all benchmarks interleaved over
    ``rounds`` after a warm-up (compilation, caches); with ``alternate``, every other
    round in the reverse order, so that no benchmark always runs first in its round."""
    for f in benchmarks.values():
        for i in range(min(count, 5)):
            f(i)
    wall: dict[str, list[float]] = {name: [] for name in benchmarks}
    cpu: dict[str, list[float]] = {name: [] for name in benchmarks}
    names = list(benchmarks)
    for r in range(rounds):
        for name in names[::-1] if alternate and r % 2 else names:
            f = benchmarks[name]
            calls = 0
            start, start_cpu = time.perf_counter(), time.process_time()
            for i in range(count):
                n = f(i)
                calls += n if isinstance(n, int) else 1
            wall[name].append((time.perf_counter() - start) / calls * 1e6)
            cpu[name].append((time.process_time() - start_cpu) / calls * 1e6)
    return wall, cpu


def interleaved(benchmarks: dict[str, Benchmark], count: int, rounds: int) -> dict[str, dict]:
    """``{name: stats}`` of the wall time per call (``interleaved_samples``)."""
    wall, _ = interleaved_samples(benchmarks, count, rounds)
    return {name: sample_stats(s) for name, s in wall.items()}
