"""Both targets elaborate and write what their users need; the de10nano estimate runs Yosys."""
import json
import os
import re

import pytest

from soc.base import BOARD_ROM_SIZE, REPO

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
    assert "| eth_ref_clk | GPIO1[0] | JP7 pin 1 | Y15 |" in pins and "| lh_sensor7 |" in pins
    assert "| myo1_miso | GPIO0[8] | JP1 pin 9 | AF4 | weak pull-up |" in pins
    assert "| lh_sensor0 | GPIO0[12] | JP1 pin 15 | AE23 |" in pins      # after 5 V / GND
    assert "| 3.3 V | - | JP7 pin 29 | - | power |" in pins
    # the board I/O this build uses: console UART, LEDs, the CN's node-id switches
    assert "| serial_tx | - | Arduino header ARDUINO_IO[14] (SDA position) | AH9 |" in pins
    assert "| serial_rx | - | Arduino header ARDUINO_IO[15] (SCL position) | AG11 |" in pins
    assert "| user_led7 | - | LED7 | AA23 | LED chaser |" in pins
    assert "| user_sw3 | - | SW3 | W20 | POWERLINK node id bit 3 |" in pins
    regs = open(os.path.join(de10nano_build, "docs", "registers.md")).read()
    addr = csr["csr_registers"]["timestamp_value"]["addr"]
    assert f"| value | 0x{addr:08x} | ro | 63:0 |" in regs
    hdr = open(os.path.join(de10nano_build, "software", "include", "roboy", "timestamp_regs.h")).read()
    assert "#define TIMESTAMP_VALUE_WIDTH 64\n#define TIMESTAMP_VALUE_MASK 0xffffffffffffffffULL" in hdr
    myo = open(os.path.join(de10nano_build, "software", "include", "roboy", "myocontrol_regs.h")).read()
    assert "#define MYOCONTROL_CTRL5_DEADBAND_OFFSET 3" in myo     # the firmware compiled with it


def _sdc_clocks(sdc, v):
    """Every clock of the design: the .sdc's own and the PLL's outputs (derive_pll_clocks names
    them by net: sys_clk, with an RMII PHY rmii_rx_clk)."""
    return (re.findall(r"^create_clock -name (\w+)", sdc, re.M)
            + re.findall(r"^assign (\w+) = \w*crg_clkout\d+;", v, re.M))


def test_de10nano_quartus_constraints(de10nano_build):
    """The .qsf has the family and a pull-up on every MISO pin; the .sdc constrains every
    top-level port once (RMII delays from DP83848 figures, the rest asynchronous), every
    clock is in one clock group, and no clock is cut in one direction only."""
    from soc.quartus import DP83848, top_ports
    gw = os.path.join(de10nano_build, "gateware")
    qsf = open(os.path.join(gw, "terasic_de10nano.qsf")).read()
    sdc = open(os.path.join(gw, "terasic_de10nano.sdc")).read()
    v = open(os.path.join(gw, "terasic_de10nano.v")).read()
    ports = top_ports(v)
    assert 'set_global_assignment -name FAMILY "Cyclone V"' in qsf
    pulled = re.findall(r"-name WEAK_PULL_UP_RESISTOR ON -to (\S+)", qsf)
    assert sorted(pulled) == ["myo_spi0_miso", "myo_spi1_miso"]
    assert sorted(p for p in ports["in"] if p.endswith("_miso")) == sorted(pulled)
    assert "derive_clock_uncertainty" in sdc and "derive_pll_clocks" in sdc
    # LiteEth's eth_rx/eth_tx are sys_clk by assignment: no clock of their own
    assert not re.search(r"create_clock .*eth_(rx|tx)_clk", sdc)
    assert "set_false_path -from [get_clocks" not in sdc
    groups = re.findall(r"-group \[get_clocks \{([^}]*)\}\]", sdc)
    assert [g.split() for g in groups] == [["clk50"], ["sys_clk", "rmii_rx_clk", "rmii_ref_clk"]]
    # RX is captured at the valid window's centre by the PLL's second output (12.05 ns after
    # sys rising), in the I/O cells, on the PHY launch's second capture edge
    assert ("set_multicycle_path -setup -end 2 -from [get_clocks {rmii_ref_clk}] "
            "-to [get_clocks {rmii_rx_clk}]") in sdc
    assert re.findall(r"FAST_INPUT_REGISTER ON -to (\S+)", qsf) == ["rmii_eth_crs_dv",
                                                                   "rmii_eth_rx_data[*]"]
    assert re.search(r"\.CLK1_PHASE_SHIFT\s+\(\d+'d12050\)", v)
    assert re.search(r"assign rmii_rx_clk = \w*crg_clkout1;", v)
    cap = re.search(r"always @\(posedge rmii_rx_clk\) begin\n(.*?)\nend", v, re.S).group(1)
    assert re.search(r"<= rmii_eth_rx_data;", cap) and re.search(r"<= rmii_eth_crs_dv;", cap)
    assert sorted(_sdc_clocks(sdc, v)) == sorted(c for g in groups for c in g.split())
    assert "create_clock -name rmii_ref_clk -period 20.000 -waveform {10.000 20.000}" in sdc
    t = DP83848
    for kind, lim, value in (("input", "max", 14.0 + 1.0), ("input", "min", 2.0 + 0.1),
                             ("output", "max", 4.0 + 1.0), ("output", "min", 0.1 - 2.0)):
        ports_ = re.findall(rf"set_{kind}_delay -clock rmii_ref_clk -{lim} {value:.3f} "
                            rf"\[get_ports \{{([^}}]*)\}}\]", sdc)
        want = ["rmii_eth_crs_dv", "rmii_eth_rx_data[*]"] if kind == "input" else \
            ["rmii_eth_tx_en", "rmii_eth_tx_data[*]"]
        assert [p.split() for p in ports_] == [want], (kind, lim)
    assert t.input_delay_max == 15.0 and t.output_delay_min == pytest.approx(-1.9)
    # every port is constrained exactly once per direction
    cut_from = " ".join(re.findall(r"set_false_path -from \[get_ports \{([^}]*)\}\]", sdc)).split()
    cut_to = " ".join(re.findall(r"set_false_path -to \[get_ports \{([^}]*)\}\]", sdc)).split()
    delayed_in = ["rmii_eth_crs_dv", "rmii_eth_rx_data[*]"]
    delayed_out = ["rmii_eth_tx_en", "rmii_eth_tx_data[*]"]
    assert sorted(cut_from + delayed_in + ["clk50"]) == sorted(ports["in"])
    assert sorted(cut_to + delayed_out) == sorted(ports["out"])
    assert {"myo_spi0_miso", "user_sw3", "serial_rx", "lighthouse_sensors[*]"} <= set(cut_from)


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


@pytest.fixture(scope="module")
def de10nano_mn_build(tmp_path_factory):
    """An MN build with the host port (issue 15): the POWERLINK PHY and the host port's PHY."""
    from soc.pins import plan_pins
    from targets import de10nano
    out = str(tmp_path_factory.mktemp("de10nano") / "mn")
    plan = plan_pins(spi_buses=1, boards_per_bus=1, sensors=2, ethernet=True, host_ethernet=True)
    de10nano.build(out, plan, run_quartus=False, powerlink="mn")
    return out, plan


def _gw(out, ext):
    return open(os.path.join(out, "gateware", f"terasic_de10nano.{ext}")).read()


def test_de10nano_powerlink_mn(de10nano_mn_build):
    """An MN build: the isochronous engine between the pads and LiteEth, no node-id switches."""
    out, _ = de10nano_mn_build
    top, qsf = _gw(out, "v"), _gw(out, "qsf")
    assert "pl_iso pl_iso(" in top and "pl_cn" not in top and "user_sw" not in qsf
    assert re.search(r"^assign eth_tx_clk = eth_clk;", top, re.M)
    csr = json.load(open(os.path.join(out, "csr.json")))
    assert {"pl_iso_ctrl", "pl_iso_soa_count"} <= set(csr["csr_registers"])


def test_de10nano_mn_host_port_pins_and_csrs(de10nano_mn_build):
    """Both RMII PHYs at the plan's FPGA pins (POWERLINK GPIO_1[0..9], host port GPIO_1[10..19]),
    the host port's PHY clocked from sys like the first, its CSRs and buffers in csr.csv."""
    from soc.pins import RMII_SIGNALS
    out, plan = de10nano_mn_build
    top, qsf = _gw(out, "v"), _gw(out, "qsf")
    pinout = open(os.path.join(out, "pinout.md")).read()
    for prefix, first in (("eth", 0), ("hosteth", 10)):
        for i, s in enumerate(RMII_SIGNALS):
            sig = f"{prefix}_{s}"
            assert plan.assign[sig] == ("gpio1", first + i)
            port = f"rmii_{prefix}_{s[:-1]}[{s[-1]}]" if s[-1] in "01" else f"rmii_{prefix}_{s}"
            assert re.search(rf"-to {re.escape(port)} Pin_{plan.fpga_pin(sig)}\n", qsf), port
    assert "| hosteth_ref_clk | GPIO1[10] | JP7 pin 13 | AG25 |" in pinout
    assert "| hosteth_rst_n | GPIO1[19] | JP7 pin 22 | AG21 |" in pinout
    # the host port's PHY: its domains are sys through the eth domain, its X1 driven by a DDIO
    assert re.search(r"^assign hosteth_rx_clk = eth_clk;", top, re.M)
    assert re.search(r"^assign hosteth_tx_clk = eth_clk;", top, re.M)
    assert re.search(r"\.dataout\s*\(rmii_hosteth_ref_clk\)", top)
    assert "ethcore_hostbone (LiteEthUDPIPCore)" in top and "hostbone (LiteEthEtherbone)" in top
    rows = [ln.split(",") for ln in open(os.path.join(out, "csr.csv")).read().splitlines()]
    regs = {r[1] for r in rows if r[0] == "csr_register"}
    assert {f"hostport_{n}" for n in ("rx_status", "rx_ip", "rx_port", "rx_release", "rx_count",
                                      "rx_dropped_full", "rx_dropped_long", "tx_ip", "tx_port",
                                      "tx_length", "tx_start", "tx_busy", "tx_count")} <= regs
    mems = {r[1]: int(r[3]) for r in rows if r[0] == "memory_region"}
    assert mems["hostrx"] == 1024 and mems["hosttx"] == 2048


def test_de10nano_mn_host_port_constraints(de10nano_mn_build):
    """Each PHY's data timed against its own forwarded clock, both clocks with sys in one
    group, LiteX's clocks of both PHYs' eth_rx/eth_tx removed, every port constrained once."""
    from soc.quartus import top_ports
    out, _ = de10nano_mn_build
    sdc, qsf = _gw(out, "sdc"), _gw(out, "qsf")
    ports = top_ports(_gw(out, "v"))
    assert not re.search(r"create_clock .*eth_(rx|tx)_clk", sdc)
    assert "set_false_path -from [get_clocks" not in sdc
    assert "WEAK_PULL_UP_RESISTOR ON -to myo_spi0_miso" in qsf
    groups = re.findall(r"-group \[get_clocks \{([^}]*)\}\]", sdc)
    assert [g.split() for g in groups] == [["clk50"], ["sys_clk", "rmii_rx_clk", "rmii_ref_clk",
                                                       "rmii_host_ref_clk"]]
    # both PHYs' RX through the one capture clock (same forwarding, same figures)
    for clk in ("rmii_ref_clk", "rmii_host_ref_clk"):
        assert (f"set_multicycle_path -setup -end 2 -from [get_clocks {{{clk}}}] "
                f"-to [get_clocks {{rmii_rx_clk}}]") in sdc
    assert re.findall(r"FAST_INPUT_REGISTER ON -to (\S+)", qsf) == [
        "rmii_eth_crs_dv", "rmii_eth_rx_data[*]", "rmii_hosteth_crs_dv", "rmii_hosteth_rx_data[*]"]
    assert sorted(_sdc_clocks(sdc, _gw(out, "v"))) == sorted(c for g in groups for c in g.split())
    delayed_in, delayed_out = [], []
    for prefix, clk in (("rmii_eth", "rmii_ref_clk"), ("rmii_hosteth", "rmii_host_ref_clk")):
        assert f"create_clock -name {clk} -period 20.000 -waveform {{10.000 20.000}}" in sdc
        assert f"set_clock_latency -source -late 5.000 [get_clocks {{{clk}}}]" in sdc
        for kind, lim, value in (("input", "max", 15.0), ("input", "min", 2.1),
                                 ("output", "max", 5.0), ("output", "min", -1.9)):
            got = re.findall(rf"set_{kind}_delay -clock {clk} -{lim} {value:.3f} "
                             rf"\[get_ports \{{([^}}]*)\}}\]", sdc)
            want = [f"{prefix}_crs_dv", f"{prefix}_rx_data[*]"] if kind == "input" else \
                [f"{prefix}_tx_en", f"{prefix}_tx_data[*]"]
            assert [p.split() for p in got] == [want], (prefix, kind, lim)
        delayed_in += [f"{prefix}_crs_dv", f"{prefix}_rx_data[*]"]
        delayed_out += [f"{prefix}_tx_en", f"{prefix}_tx_data[*]"]
        assert f"set_false_path -to [get_ports {{{prefix}_ref_clk}}]" in sdc
    cut_from = " ".join(re.findall(r"set_false_path -from \[get_ports \{([^}]*)\}\]", sdc)).split()
    cut_to = " ".join(re.findall(r"set_false_path -to \[get_ports \{([^}]*)\}\]", sdc)).split()
    assert sorted(cut_from + delayed_in + ["clk50"]) == sorted(ports["in"])
    assert sorted(cut_to + delayed_out) == sorted(ports["out"])
    assert {"rmii_hosteth_mdio", "rmii_hosteth_rst_n", "rmii_hosteth_mdc"} <= set(cut_to)


def test_de10nano_mn_firmware_has_the_motor_service(de10nano_mn_build):
    """pl_host.c is compiled in when csr.h has the hostport CSRs (CSR_HOSTPORT_BASE)."""
    out, _ = de10nano_mn_build
    sw = os.path.join(out, "software")
    assert "#define CSR_HOSTPORT_BASE" in open(os.path.join(sw, "include", "generated", "csr.h")).read()
    fw = os.path.join(sw, "firmware")
    symbols = open(os.path.join(fw, "firmware.elf.map")).read()
    assert re.search(r"0x[0-9a-f]+\s+host_poll\n", symbols)
    assert re.search(r"0x[0-9a-f]+\s+host_parse\n", symbols)
    image = open(os.path.join(fw, "firmware.bin"), "rb").read()
    assert b"host_watchdog=" in image              # `pl host`'s report
    assert len(image) <= BOARD_ROM_SIZE             # soc/base.py: the board's ROM


def test_de10nano_host_port_bad_combinations(tmp_path):
    """Without the MN role, without the first PHY, or a pin on a breakout: refused before any
    generation (plan_pins and the SoC's constructor check, no build)."""
    from soc.pins import PinError, plan_pins
    from targets import de10nano
    with pytest.raises(ValueError, match="needs the RMII PHY pins"):
        de10nano.build(str(tmp_path / "x"), plan_pins(spi_buses=1, boards_per_bus=1),
                       run_quartus=False, powerlink="mn")
    with pytest.raises(PinError, match="host port's RMII PHY .* needs the first one"):
        plan_pins(1, 1, host_ethernet=True)
    plan = plan_pins(1, 1, ethernet=True, host_ethernet=True)
    for role in (None, "cn"):
        with pytest.raises(ValueError, match=f"host port .* is the MN's: it needs "
                                             f"powerlink='mn', not {role!r}"):
            de10nano.DE10NanoRoboySoC(str(tmp_path / "y"), plan, powerlink=role)
    with pytest.raises(PinError, match=r"GPIO1\[12\] carries hosteth_rx_data0 of the host "
                                       r"port's RMII PHY breakout \(GPIO1\[10\.\.19\]\)"):
        plan_pins(1, 1, ethernet=True, host_ethernet=True, overrides=["myo0_sck=gpio1:12"])
