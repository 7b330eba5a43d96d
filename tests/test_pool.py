"""The studies' worker processes (``runtime/studies/pool.py``): one BLAS thread each."""

import os

from runtime.studies.pool import ONE_THREAD, worker_pool


def _blas_threads() -> dict:
    return {k: os.environ.get(k) for k in ONE_THREAD}


def test_a_worker_has_one_blas_thread_and_this_process_keeps_its_own(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    with worker_pool(2) as pool:
        seen = [pool.submit(_blas_threads).result() for _ in range(2)]
    assert seen == [ONE_THREAD, ONE_THREAD]
    assert os.environ["OPENBLAS_NUM_THREADS"] == "3"
    assert "OMP_NUM_THREADS" not in os.environ
