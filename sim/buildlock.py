"""One builder at a time per build folder.

Why: `make test` runs its tests in two processes (pytest-xdist), and a bench can run beside
it; two of them building the same model into the same folder would write each other's files
half-way (LiteX regenerates every source on each build). The lock is an advisory flock on a
sibling file ``<folder>.lock``: released by the kernel if the holder dies, so a killed build
never leaves a stale lock behind."""
import fcntl
import functools
import os
import uuid
from contextlib import contextmanager

__all__ = ["build_lock", "locked_build", "once_per_run"]

_PROCESS_RUN = uuid.uuid4().hex


@contextmanager
def build_lock(folder):
    """Hold the build lock of ``folder`` (blocks while another process holds it)."""
    folder = os.path.abspath(str(folder))
    os.makedirs(os.path.dirname(folder), exist_ok=True)
    with open(folder.rstrip("/") + ".lock", "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def locked_build(fn):
    """Decorator for a build function whose first argument is its output folder."""
    @functools.wraps(fn)
    def build(out_dir, *args, **kw):
        with build_lock(out_dir):
            return fn(out_dir, *args, **kw)
    return build


def once_per_run(folder, build):
    """Call ``build()`` for ``folder`` unless a process of this test run already did: the
    pytest-xdist workers of one `make test` share PYTEST_XDIST_TESTRUNUID (a plain pytest
    process is a run of its own). Why: a second worker must neither compile the model again
    nor regenerate its files under the first worker's running models; it waits for the first
    build, then uses it."""
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID", _PROCESS_RUN)
    marker = os.path.abspath(str(folder)).rstrip("/") + ".run"
    with build_lock(marker):
        if os.path.exists(marker) and open(marker).read() == run:
            return
        build()
        with open(marker, "w") as f:
            f.write(run)
