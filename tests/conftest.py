"""How `make test` shares its two processes (pytest-xdist, `-n 2 --dist loadgroup`).

Each test module is one unit of work, run whole in one process: its module-scoped fixtures
(a running model, a namespace) then start once and its tests keep their file order. Results
shared by several modules go with them: the lighthouse models' jobs (tests/lighthouse/
conftest.py `vjobs`) are computed once, so every module using them is one unit. Models built
for the whole run (tests/soc/conftest.py `sim_build`, tests/plnet_model.py, the POWERLINK
`pl_build`) are built once per run by whichever process needs them first
(sim/buildlock.py once_per_run) and run from private folders, so their users may be spread.
The bench smokes (tests/test_bench.py) are units of their own.

The slowest units are handed out first, so that the two processes end together (measured in
a cold `make test`, seconds; a unit not listed is short)."""
import os
import re

import pytest

from sim.buildlock import once_per_run

SLOW_UNITS = {                       # unit -> seconds in a cold run (CI, 2 cores)
    "tests/soc/test_system.py": 700,
    "tests/host/test_mnport.py": 560,
    "tests/powerlink/test_plnet.py": 500,
    "lighthouse-jobs": 450,
    "tests/soc/test_targets.py": 400,
    "tests/powerlink/test_cdc_boot.py": 300,
    "tests/test_bench.py::test_smoke[hostport.py]": 110,
    "tests/powerlink/test_myocontrol.py": 110,
    "tests/soc/test_console_input.py": 100,
    "tests/lighthouse/test_units.py": 150,
}
SHARED_BY_FIXTURE = {"vjobs": "lighthouse-jobs"}


def unit(item):
    for fixture, group in SHARED_BY_FIXTURE.items():
        if fixture in item.fixturenames:
            return group
    path = item.nodeid.split("::")[0]
    return item.nodeid if path == "tests/test_bench.py" else path


@pytest.hookimpl(tryfirst=True)       # before xdist's hook turns the group into a nodeid suffix
def pytest_collection_modifyitems(config, items):
    for item in items:
        # xdist appends "@<group>" to the test's id, which cocotb's runner makes a file name
        item.add_marker(pytest.mark.xdist_group(re.sub(r"[^\w.-]", "_", unit(item))))
    # slowest units first; a stable sort keeps every unit's own test order
    items.sort(key=lambda it: -SLOW_UNITS.get(unit(it), 0))


@pytest.fixture(scope="session")
def sim_build():
    """The `make sim` SoC (tests/soc/conftest.py SIM_OUT), built once per run."""
    from targets import sim
    from tests.soc.conftest import BOARDS, SENSORS, SIM_OUT
    once_per_run(SIM_OUT, lambda: sim.build(SIM_OUT, spi_buses=1, boards_per_bus=BOARDS,
                                            sensors=SENSORS))
    return SIM_OUT


@pytest.fixture(scope="session")
def pl_build():
    """The firmware-only POWERLINK node SoC (tests/powerlink/conftest.py BUILD), once per run;
    no MyoControl buses (its nodes run without boards: smaller, faster)."""
    if os.geteuid() != 0:
        pytest.skip("POWERLINK tests need root (network namespace, TAP devices)")
    from targets import sim
    from tests.powerlink.conftest import BUILD
    once_per_run(BUILD, lambda: sim.build(BUILD, ethernet=True, spi_buses=0))
    return BUILD


@pytest.fixture(scope="session")
def plnet_build():
    """The plnet model (tests/plnet_model.py), once per run."""
    from tests import plnet_model
    return plnet_model.build()
