"""Helpers shared by the benchmark scripts (not a benchmark itself: the name starts with _)."""

from __future__ import annotations

import os

import numpy as np


def timing_stats(samples) -> dict:
    """Median, p99, max and min [s] and the count of wall-time samples."""
    s = np.asarray(samples, dtype=float)
    return {"median_s": float(np.median(s)), "p99_s": float(np.percentile(s, 99)),
            "max_s": float(s.max()), "min_s": float(s.min()), "n": int(s.size)}


def pin() -> str:
    """One core; with MOTIONCUE_BENCH_RT=1 also SCHED_FIFO, as a real-time loop would run."""
    if hasattr(os, "sched_setaffinity"):
        cpus = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpus[-1]})
    if os.environ.get("MOTIONCUE_BENCH_RT") == "1" and hasattr(os, "sched_setscheduler"):
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
            return "SCHED_FIFO 10"
        except OSError:
            return "normal (SCHED_FIFO not permitted)"
    return "normal"


def machine() -> dict:
    """What the numbers were measured on."""
    import platform as _pyplatform

    return {"python": _pyplatform.python_version(), "cpus": os.cpu_count(),
            "processor": _pyplatform.processor() or _pyplatform.machine()}


def jitter_floor(work_s: float = 0.003, samples: int = 2000) -> dict:
    """The machine's own spread: wall time of one fixed, deterministic workload repeated.

    The workload (a chain of 120 x 120 matrix products, single thread) is sized to about
    ``work_s`` seconds, the order of a controller step. Whatever spread it shows (p99 over
    median) comes from the machine (hypervisor, caches, clocks), not from the code, so it is the
    floor under any p99 measured on the same machine. Call it in a pinned process.
    """
    import gc
    import time

    a = np.random.default_rng(0).random((120, 120))

    def work(n):
        x = a
        for _ in range(n):
            x = a @ x
            x /= np.abs(x).max()

    tic = time.perf_counter()
    work(200)
    reps = max(1, int(round(200 * work_s / (time.perf_counter() - tic))))
    gc.disable()
    try:
        t = []
        for _ in range(samples):
            tic = time.perf_counter()
            work(reps)
            t.append(time.perf_counter() - tic)
    finally:
        gc.enable()
    stats = timing_stats(t)
    return {**stats, "p99_over_median": stats["p99_s"] / stats["median_s"], "products": reps,
            "loadavg": list(os.getloadavg())}
