"""Local worker processes for the studies (campaigns, searches): spawned, one BLAS thread.

A run uses NumPy for small arrays only; OpenBLAS's threads, started by the first matrix
product, spin while they wait, and took 2.6-3.1 % of a batch worker's samples (perf),
on the core the other worker needs. Each worker is started with one BLAS thread.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor

#: The variables that set the BLAS thread count, as the workers get them.
ONE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


@contextlib.contextmanager
def worker_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """``workers`` spawned processes, each with one BLAS thread (this process unchanged)."""
    saved = {k: os.environ.get(k) for k in ONE_THREAD}
    os.environ.update(ONE_THREAD)  # read by a worker when it imports NumPy
    try:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            yield pool
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
