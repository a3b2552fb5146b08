"""Verilator jobs of the lighthouse tests: built once (cached by Verilog hash) and run two at a
time in the background as soon as the first test needs any of them (2 cores)."""
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

_locks, _builds, _guard = {}, {}, threading.Lock()


def built(**kw):
    from sim.lighthouse.verilator import build
    key = tuple(sorted(kw.items()))
    with _guard:
        lock = _locks.setdefault(key, threading.Lock())
    with lock:
        if key not in _builds:
            _builds[key] = build(**kw)
    return _builds[key]


@pytest.fixture(scope="session")
def vjobs():
    """name -> Future of the job's result; every job is submitted at once."""
    import jobs
    pool = ThreadPoolExecutor(2)
    futs = {name: pool.submit(fn, built) for name, fn in jobs.JOBS.items()}
    yield futs
    pool.shutdown(wait=True, cancel_futures=True)
