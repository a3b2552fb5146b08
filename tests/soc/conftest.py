"""Fixtures of the sim SoC's tests; the model itself is tests/conftest.py `sim_build`."""
import os
import socket

import pytest

from soc.base import REPO

SIM_OUT = os.path.join(REPO, "build", "test-sim")
SENSORS, BOARDS = 8, 2          # the `make sim` SoC (sim/scenes/default.yaml's object)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def console(sim_build):
    from soc.console import SimConsole
    with SimConsole(sim_build, port=free_port()) as con:
        yield con
