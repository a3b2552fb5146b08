"""Both targets elaborate and write what their users need; the de10nano estimate runs Yosys."""
import json
import os
import re

import pytest

from soc.base import REPO

DE10_OUT = os.path.join(REPO, "build", "test-de10nano")


@pytest.fixture(scope="module")
def de10nano_build():
    from soc.pins import plan_pins
    from targets import de10nano
    plan = plan_pins(spi_buses=2, boards_per_bus=3, sensors=8, ethernet=True, esp_bridge=True)
    de10nano.build(DE10_OUT, plan, run_quartus=False)
    return DE10_OUT


def test_de10nano_project_files(de10nano_build):
    gw = os.path.join(de10nano_build, "gateware")
    qsf = open(os.path.join(gw, "terasic_de10nano.qsf")).read()
    assert "set_global_assignment -name DEVICE 5CSEBA6U23I7" in qsf
    assert re.search(r"-to serial_tx Pin_AH9", qsf) and re.search(r"-to clk50 Pin_V11", qsf)
    assert "SYSTEMVERILOG_FILE src/timestamp.v" in qsf and "src/myocontrol.v" in qsf
    assert "SYSTEMVERILOG_FILE src/VexRiscv.v" in qsf and not re.search(r"_FILE /", qsf)
    # MyoControl bus 1 (2 buses x 3 boards): its SCK on GPIO_0[6] = AF7, 3 slave selects.
    assert re.search(r"-to myo_spi1_sck Pin_AF7", qsf)
    assert len(re.findall(r"set_location_assignment .* -to myo_spi1_ss_n\[\d\]", qsf)) == 3
    sdc = open(os.path.join(gw, "terasic_de10nano.sdc")).read()
    assert "create_clock" in sdc and "20.0" in sdc   # 50 MHz board clock
    top = open(os.path.join(gw, "terasic_de10nano.v")).read()
    assert "timestamp timestamp(" in top and "VexRiscv VexRiscv(" in top
    assert "myocontrol myocontrol(" in top and "lighthouse lighthouse(" in top
    # The MAC's clocks come from sys through the eth domain, never from themselves (LiteEth's
    # refclk_cd="sys" produced `assign eth_tx_clk = eth_tx_clk;`, a MAC without a clock).
    assert not re.search(r"^assign (\w+) = \1;", top, re.M)
    assert re.search(r"^assign eth_tx_clk = eth_clk;", top, re.M)
    assert re.search(r"^assign eth_clk = \w*sys_clk\w*;", top, re.M)
    assert re.search(r"-to lighthouse_sensors\[7\] Pin_AD17", qsf)    # GPIO_0[19]
    assert re.search(r"-to esp_spi_cs_n Pin_AB23", qsf)              # GPIO_0[23]
    csr = json.load(open(os.path.join(de10nano_build, "csr.json")))
    assert {"timestamp_latch", "timestamp_value", "timestamp_clk_hz"} <= set(csr["csr_registers"])
    assert {"myocontrol_setpoint5", "myocontrol_status5", "myocontrol_bus_rate1",
            "lighthouse_latest7", "lighthouse_hit_ts", "lighthouse_ootx_id1"} <= set(csr["csr_registers"])
    assert csr["constants"]["config_clock_frequency"] == 50_000_000
    fw = os.path.join(de10nano_build, "software", "firmware", "firmware.bin")
    assert 1024 < os.path.getsize(fw) < 0x10000
    pins = open(os.path.join(de10nano_build, "pinout.md")).read()
    assert "| eth_ref_clk | GPIO1[0] | Y15 |" in pins and "| lh_sensor7 |" in pins
    regs = open(os.path.join(de10nano_build, "docs", "registers.md")).read()
    addr = csr["csr_registers"]["timestamp_value"]["addr"]
    assert f"| value | 0x{addr:08x} | ro | 63:0 |" in regs
    hdr = open(os.path.join(de10nano_build, "software", "include", "roboy", "timestamp_regs.h")).read()
    assert "#define TIMESTAMP_VALUE_WIDTH 64" in hdr


def test_de10nano_estimate(de10nano_build):
    from soc.estimate import CAPACITY, estimate
    c = estimate(os.path.join(de10nano_build, "gateware"), "terasic_de10nano")
    # A VexRiscv SoC is a few thousand LUTs (toolchain notes: ~2.95k, ~2.0k FFs).
    assert 1500 < c["luts"] < 20000 and 1000 < c["ffs"] < 20000
    assert 0 < c["m10k"] < CAPACITY["m10k"] and c["dsp"] >= 1


def test_sim_elaborates_with_the_same_cores(sim_build):
    csr = json.load(open(os.path.join(sim_build, "csr.json")))
    assert {"timestamp_latch", "timestamp_value"} <= set(csr["csr_registers"])
    assert os.path.exists(os.path.join(sim_build, "gateware", "obj_dir", "Vsim"))
