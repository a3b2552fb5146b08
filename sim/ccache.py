"""ccache for the C and C++ compiles of a build (LiteX's software, Verilator's models).

Why: a cold `make test` builds eight LiteX SoCs, and each compiles the same picolibc, LiteX
BIOS libraries and sim modules again; every Verilator model compiles Verilator's own runtime
again. With ccache every repeat is a cache hit (measured, docs/simulation.md: the `make sim`
SoC built after a POWERLINK sim SoC 92.7 -> 64.3 CPU s; a build that finds nothing in the
cache pays 7 s more, in ccache's depend mode - its preprocessor mode cost 14 s).

The cache is ``build/ccache`` (ignored). ``CCACHE_BASEDIR`` is the build's own folder, so the
paths inside it are hashed relative to the compiler's working directory and two builds in
different folders share their objects; the working directory itself is not hashed
(``CCACHE_NOHASHDIR``: only debug-info paths differ, which nothing here reads); depend mode
(``CCACHE_DEPEND``) takes the headers from the compiler's -MD output instead of running the
preprocessor a second time (every compile here writes one; others fall back). A machine
without ccache builds as before (scripts/setup.sh installs it); ``ROBOY_CCACHE=0`` turns it
off; ``ROBOY_CCACHE_DIR`` puts the cache elsewhere (the benches' cold builds: an empty one)."""
import functools
import os
import shutil
import tempfile
from contextlib import contextmanager

__all__ = ["CACHE_DIR", "cached_compiles", "empty_cache", "enabled", "env", "for_build",
           "variables"]

CACHE_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                         "build", "ccache")


def enabled():
    """True when builds go through ccache: installed and not turned off by ROBOY_CCACHE=0."""
    flag = os.environ.get("ROBOY_CCACHE", "1")
    if flag not in ("0", "1"):
        raise ValueError(f"ROBOY_CCACHE must be 0 or 1, not {flag!r}")
    return flag == "1" and shutil.which("ccache") is not None


def variables(base):
    """The environment variables for a build in folder ``base`` ({} without ccache):
    CCACHE for LiteX's software Makefiles (also its meson cross file for picolibc), OBJCACHE
    for Verilator's verilated.mk."""
    if not enabled():
        return {}
    return {"CCACHE": "ccache", "OBJCACHE": "ccache",
            "CCACHE_DIR": os.environ.get("ROBOY_CCACHE_DIR", CACHE_DIR),
            "CCACHE_BASEDIR": os.path.abspath(str(base)), "CCACHE_NOHASHDIR": "1",
            "CCACHE_DEPEND": "1"}


def env(base):
    """A copy of os.environ with variables(base): for a subprocess of our own."""
    return dict(os.environ, **variables(base))


@contextmanager
def _environ(new):
    """os.environ with ``new`` while the block runs; the previous values restored after it."""
    old = {k: os.environ.get(k) for k in new}
    os.environ.update(new)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def for_build(base):
    """os.environ with variables(base) while a build runs in this process (LiteX's Builder
    starts its makes itself)."""
    return _environ(variables(base))


@contextmanager
def empty_cache():
    """Builds inside the block use a new, empty cache (a cold build's figure in the benches,
    whatever the tests' cache holds); it is removed after the block."""
    with tempfile.TemporaryDirectory(prefix="roboy-ccache-") as d, \
            _environ({"ROBOY_CCACHE_DIR": d}):
        yield d


def cached_compiles(fn):
    """Decorator for a build function whose first argument is its output folder: its
    compiles go through ccache with that folder as the base (for_build)."""
    @functools.wraps(fn)
    def build(out_dir, *args, **kw):
        with for_build(out_dir):
            return fn(out_dir, *args, **kw)
    return build
