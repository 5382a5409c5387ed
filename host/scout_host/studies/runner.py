"""Parallel map for sweeps: a local process pool by default, a Dask cluster with a scheduler
address. Both run the same picklable tasks (tasks.evaluate) and return results in order."""
from __future__ import annotations

import ctypes
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor


def single_thread_blas() -> None:
    """Limit OpenBLAS to one thread in this process. The closed loops solve many tiny Riccati
    and linear systems; OpenBLAS's threads make a 6-state Riccati solve 4-10x slower on this
    2-core machine, and parallelism comes from the pool instead. Works after numpy is imported
    (env variables would not), on every OpenBLAS the process has loaded (numpy's, scipy's)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    try:
        with open("/proc/self/maps") as f:
            libs = {line.split()[-1] for line in f if "openblas" in line.lower() and "/" in line}
    except OSError:
        return
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for sym in ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                    "openblas_set_num_threads64_", "openblas_set_num_threads"):
            fn = getattr(lib, sym, None)
            if fn is not None:
                fn(ctypes.c_int(1))
                break


class Runner:
    """with Runner(scheduler=None, workers=None) as r: r.map(fn, items) -> list.

    Local: a process pool of `workers` (default: all cores) forked from this process, so models
    already compiled here are inherited rather than rebuilt; workers == 1 runs inline.
    scheduler: the address of a Dask distributed scheduler ("tcp://host:8786"); the workers
    there need this package installed (they compile each robot model once per process)."""

    def __init__(self, scheduler: str | None = None, workers: int | None = None):
        self.scheduler = scheduler
        self.workers = workers or os.cpu_count() or 1
        self._pool = None
        self._client = None

    def __enter__(self):
        if self.scheduler:
            from distributed import Client
            self._client = Client(self.scheduler, set_as_default=False)
        elif self.workers > 1:
            self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("fork"),
                                             initializer=single_thread_blas)
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
        if self._client is not None:
            self._client.close()
        return False

    @property
    def kind(self) -> str:
        return f"dask {self.scheduler}" if self.scheduler else f"{self.workers} local process(es)"

    def map(self, fn, items) -> list:
        items = list(items)
        if not items:
            return []
        if self._client is not None:
            futures = self._client.map(fn, items, pure=False)
            return self._client.gather(futures)
        if self._pool is not None and len(items) > 1:
            return list(self._pool.map(fn, items))
        return [fn(x) for x in items]
