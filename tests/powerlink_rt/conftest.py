"""One Verilator build of the 5-CN network, shared by the network tests (~25 s the first
time, cached under build/powerlink_rt/)."""
import shutil

import pytest

from sim.powerlink import vsim


@pytest.fixture(scope="session")
def model():
    if not shutil.which("verilator"):
        pytest.skip("verilator not installed")
    return vsim.build(5)
