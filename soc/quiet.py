"""Send the chatty output of LiteX's builder (make, meson, ninja, Verilator) to a log file,
keeping the console for progress lines; on failure the log's tail is shown."""
import contextlib
import logging
import os
import sys

__all__ = ["build_log"]


@contextlib.contextmanager
def build_log(path, verbose=False):
    if verbose:
        yield
        return
    os.makedirs(os.path.dirname(path), exist_ok=True)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    log = open(path, "w")
    root = logging.getLogger()
    level = root.level
    os.dup2(log.fileno(), 1)
    os.dup2(log.fileno(), 2)
    root.setLevel(logging.WARNING)
    ok = False
    try:
        yield
        ok = True
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(saved[0])
        os.close(saved[1])
        log.close()
        root.setLevel(level)
        if not ok:
            with open(path, errors="replace") as f:
                tail = f.read()[-3000:]
            sys.stderr.write(f"--- last lines of {path} ---\n{tail}\n--- end of {path} ---\n")
