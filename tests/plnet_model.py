"""The one plnet model of a test run (build/plnet-test: the MN with its host port, a hub and
5 CNs), shared by tests/powerlink/test_plnet.py and tests/host/test_mnport.py: built (or
found up to date) once per pytest session, never compiled twice."""
import os

from sim.buildlock import once_per_run
from soc.base import REPO

BUILD = os.path.join(REPO, "build", "plnet-test")
N = 5
_built = []


def build(port=2460):
    """Builds the model once per session (later calls: the path); ``port`` is the build's
    default console port only (each run writes its own sim_config.js)."""
    if not _built:
        from targets import plnet
        once_per_run(BUILD, lambda: plnet.build(BUILD, n_cns=N, port=port))
        _built.append(BUILD)
    return BUILD
