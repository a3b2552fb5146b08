"""CN motor objects mapped to MyoControl: an MN and one CN whose build has MyoControl with one
SPI bus of two virtual motor boards (the sim's plant models). The MN's PReq setpoint/mode for
motor k < 2 lands in the CN's MyoControl registers (setpoint<k>, ctrl<k>.mode/.enable) and the
PRes carries the board's measurements; motors 3..12 (no hardware) keep the placeholder model.

Own build (build/pl-sim-myo) and namespace; 2 Vsim processes, few cycles: ~20 s of test,
~10 s (cached model) to ~2 min (Verilator model compiled) of build."""
import os
import re

import pytest

from soc.base import REPO

from .conftest import CYCLE_US, cn_line, wait_for

BUILD = os.path.join(REPO, "build", "pl-sim-myo")
WORK = os.path.join(REPO, "build", "pl-test-myo")


@pytest.fixture(scope="module")
def myonet():
    if os.geteuid() != 0:
        pytest.skip("POWERLINK tests need root (network namespace, TAP devices)")
    from targets import sim
    sim.build(BUILD, ethernet=True, spi_buses=1, boards_per_bus=2)
    from sim.powerlink.netns import PlNet
    with PlNet(BUILD, WORK, 2, base_port=23470) as net:
        for n in net.nodes:
            n.start()
        yield net


def myo_row(cn, m):
    """Row m of the CN's `motors` table (MyoControl registers)."""
    r = re.search(rf"^\s*{m}\s+\d+\.\d+\s+(\w+)\s+(\d)\s+(-?\d+)\s+(-?\d+)", cn.cmd("motors"), re.M)
    return r and dict(mode=r.group(1), en=int(r.group(2)), sp=int(r.group(3)),
                      pos=int(r.group(4)))


def pres_motor(mn, cn, m):
    """PL motor m (1-based) of the last PRes of CN `cn` at the MN."""
    r = re.search(rf"^motor {m}: position=(-?\d+) velocity=(-?\d+) displacement=(-?\d+) "
                  rf"current=(-?\d+) status=0x([0-9a-f]+)", mn.cmd(f"pl motors {cn}"), re.M)
    return r and dict(pos=int(r.group(1)), vel=int(r.group(2)), status=int(r.group(5), 16))


def test_pdo_motors_drive_myocontrol(myonet):
    mn, cn = myonet.nodes
    assert "NOT_ACTIVE" in cn.cmd("pl node 1")
    assert "role: MN" in mn.cmd(f"pl mn {CYCLE_US} 1")
    wait_for("CN 1 OPERATIONAL at the MN",
             lambda: cn_line(mn, 1).get("state") == "OPERATIONAL", 120)
    # MyoControl motor 1 = PL motor 2: PWM mode; motor 0 = PL motor 1: position mode;
    # PL motor 5 has no hardware (2 boards): placeholder model, position = setpoint
    assert mn.cmd("pl set 1 2 400 3") == ""
    assert mn.cmd("pl set 1 1 1234 0") == ""
    assert mn.cmd("pl set 1 5 -77 0") == ""

    def taken():
        r1, r0 = myo_row(cn, 1), myo_row(cn, 0)
        return r1 and r0 and r1["sp"] == 400 and r0["sp"] == 1234 and (r1, r0)
    row, row0 = wait_for("CN MyoControl motors 0/1 to take the PReq setpoints", taken, 60)
    assert row["mode"] == "pwm" and row["en"] == 1, row
    assert row0["mode"] == "position" and row0["en"] == 1, row0
    regs = cn.cmd("regs myocontrol_setpoint")
    assert re.search(r"myocontrol_setpoint1\s+rw 0x00000190$", regs, re.M), regs
    assert re.search(r"myocontrol_setpoint0\s+rw 0x000004d2$", regs, re.M), regs
    # the MN sees the virtual board's measured position moving (PRes), enabled + mode pwm
    first = pres_motor(mn, 1, 2)
    assert first and first["status"] & 0x31 == 0x31, first
    moved = wait_for("PRes position of motor 2 to move under PWM",
                     lambda: (lambda p: p if p and abs(p["pos"] - first["pos"]) > 10 else None)(
                         pres_motor(mn, 1, 2)), 60)
    assert moved["pos"] > first["pos"] and moved["status"] & 0x31 == 0x31, (first, moved)
    assert myo_row(cn, 1)["pos"] > 0   # the CN's own register: the same board's position
    # beyond the hardware's count: the placeholder model, as in builds without MyoControl
    wait_for("placeholder motor 5", lambda: (lambda p: p and p["pos"] == -77)(
        pres_motor(mn, 1, 5)), 30)
    assert pres_motor(mn, 1, 5)["status"] == 0x0001
