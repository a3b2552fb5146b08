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
    de10nano.build(DE10_OUT, plan, run_quartus=False, powerlink="cn")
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
    # POWERLINK CN: the assist between the RMII pads and the MAC, node id from SW3..SW0
    assert "pl_cn pl_cn(" in top and "SYSTEMVERILOG_FILE src/pl_cn.v" in qsf
    for i, pin in enumerate(("Y24", "W24", "W21", "W20")):
        assert re.search(rf"-to user_sw{i} Pin_{pin}", qsf)
    assert re.search(r"-to rmii_eth_tx_en Pin_\w+", qsf)
    csr = json.load(open(os.path.join(de10nano_build, "csr.json")))
    assert {"pl_cn_ctrl", "pl_cn_pres", "plstrap_node"} <= set(csr["csr_registers"])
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
    # A VexRiscv SoC is a few thousand LUTs (toolchain notes: ~2.95k, ~2.0k FFs); with 6
    # motors, 8 sensors and a POWERLINK CN ~20k (measured 21.4k LUTs with 12 motors, 16 sensors).
    assert 1500 < c["luts"] < 30000 and 1000 < c["ffs"] < 30000
    assert 0 < c["m10k"] < CAPACITY["m10k"] and c["dsp"] >= 1


def test_sim_elaborates_with_the_same_cores(sim_build):
    csr = json.load(open(os.path.join(sim_build, "csr.json")))
    assert {"timestamp_latch", "timestamp_value"} <= set(csr["csr_registers"])
    assert os.path.exists(os.path.join(sim_build, "gateware", "obj_dir", "Vsim"))


def test_de10nano_powerlink_mn(tmp_path):
    """An MN build: the isochronous engine between the pads and LiteEth, no node-id switches."""
    from soc.pins import plan_pins
    from targets import de10nano
    out = str(tmp_path / "mn")
    de10nano.build(out, plan_pins(spi_buses=1, boards_per_bus=1, ethernet=True),
                   run_quartus=False, powerlink="mn")
    gw = os.path.join(out, "gateware")
    top = open(os.path.join(gw, "terasic_de10nano.v")).read()
    qsf = open(os.path.join(gw, "terasic_de10nano.qsf")).read()
    assert "pl_iso pl_iso(" in top and "pl_cn" not in top and "user_sw" not in qsf
    assert re.search(r"^assign eth_tx_clk = eth_clk;", top, re.M)
    csr = json.load(open(os.path.join(out, "csr.json")))
    assert {"pl_iso_ctrl", "pl_iso_soa_count"} <= set(csr["csr_registers"])
    with pytest.raises(ValueError, match="needs the RMII PHY pins"):
        de10nano.build(str(tmp_path / "x"), plan_pins(spi_buses=1, boards_per_bus=1),
                       run_quartus=False, powerlink="mn")
