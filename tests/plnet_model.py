"""The one plnet model of a test run (build/plnet-test: the MN with its host port, a hub and
5 CNs), shared by tests/powerlink/test_plnet.py and tests/host/test_mnport.py: built (or
found up to date) once per test run, never compiled twice (sim/buildlock.py once_per_run)."""
import os

from sim.buildlock import once_per_run
from soc.base import REPO

BUILD = os.path.join(REPO, "build", "plnet-test")
N = 5


def build(port=2460):
    """Builds the model once per test run (later calls: the path); ``port`` is the build's
    default console port only (each run writes its own sim_config.js)."""
    from targets import plnet
    once_per_run(BUILD, lambda: plnet.build(BUILD, n_cns=N, port=port))
    return BUILD
