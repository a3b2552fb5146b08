"""DE10-Nano header pin plan: allocation, capacity and conflicts."""
import pytest

from soc.pins import POWER_PINS, PinError, connector_pin, plan_pins
from targets.de10nano_platform import HEADERS


def test_rmii_first_then_buses_then_sensors():
    p = plan_pins(spi_buses=2, boards_per_bus=3, sensors=4, ethernet=True, esp_bridge=True)
    assert p.assign["lh_uart_tx"] == ("gpio0", 16) and p.assign["esp_cs_n"] == ("gpio0", 19)
    assert p.assign["eth_ref_clk"] == ("gpio1", 0) and p.assign["eth_rst_n"] == ("gpio1", 9)
    assert p.assign["myo0_sck"] == ("gpio0", 0) and p.assign["myo1_ss2_n"] == ("gpio0", 11)
    assert p.assign["lh_sensor0"] == ("gpio0", 12)
    assert p.fpga_pin("myo0_sck") == "V12" and p.fpga_pin("eth_ref_clk") == "Y15"
    locs = list(p.assign.values())
    assert len(locs) == len(set(locs)) == 10 + 2 * 6 + 4 + 1 + 3
    res = dict((name, subs) for name, _, subs in p.resources())
    assert dict(res["rmii_eth"])["rx_data"] == [HEADERS["gpio1"][2], HEADERS["gpio1"][3]]


def test_too_many_pins_names_the_count():
    with pytest.raises(PinError, match="need 81 header pins but .* have 72"):
        plan_pins(spi_buses=4, boards_per_bus=6, sensors=34, ethernet=True)
    plan_pins(spi_buses=4, boards_per_bus=6, sensors=25, ethernet=True)   # exactly 72 fits


def test_esp_bridge_needs_sensors():
    with pytest.raises(PinError, match="--esp-bridge forwards lighthouse results"):
        plan_pins(1, 1, esp_bridge=True)


def test_conflicting_and_bad_overrides():
    with pytest.raises(PinError, match="myo0_mosi and myo0_sck both assigned to GPIO0\\[7\\]"):
        plan_pins(1, 1, overrides=["myo0_sck=gpio0:7", "myo0_mosi=gpio0:7"])
    with pytest.raises(PinError, match="no signal 'lh_sensor9'"):
        plan_pins(1, 1, sensors=2, overrides=["lh_sensor9=gpio0:1"])
    with pytest.raises(PinError, match="unknown header 'gpio2'"):
        plan_pins(1, 1, overrides=["myo0_sck=gpio2:1"])
    with pytest.raises(PinError, match="index 36 not in 0..35"):
        plan_pins(1, 1, overrides=["myo0_sck=gpio0:36"])
    with pytest.raises(PinError, match="expected SIGNAL=HEADER:INDEX"):
        plan_pins(1, 1, overrides=["myo0_sck"])


def test_override_moves_the_named_signal_only():
    p = plan_pins(1, 1, overrides=["myo0_sck=gpio1:35"])
    assert p.assign["myo0_sck"] == ("gpio1", 35)
    # every other signal keeps its default pin; GPIO0[0] stays unused
    assert {s: l for s, l in p.assign.items() if s != "myo0_sck"} == \
        {s: l for s, l in p.default.items() if s != "myo0_sck"}
    assert ("gpio0", 0) not in p.assign.values() and p.moves == [] and p.move_report() == []


def test_override_onto_a_used_pin_moves_that_signal_and_says_so():
    # the issue: --pin myo0_sck=gpio0:2 re-packed mosi and miso silently
    p = plan_pins(1, 3, sensors=2, overrides=["myo0_sck=gpio0:2"])
    assert p.assign["myo0_sck"] == ("gpio0", 2)
    assert p.assign["myo0_miso"] == ("gpio0", 0)            # took the pin sck left
    moved = {s for s in p.assign if p.assign[s] != p.default[s]}
    assert moved == {"myo0_sck", "myo0_miso"}
    assert p.move_report() == ["--pin myo0_sck=gpio0:2 displaced myo0_miso: GPIO0[2] -> GPIO0[0]"]
    # two overrides: the displaced signal takes the first pin nobody uses
    p = plan_pins(1, 1, overrides=["myo0_sck=gpio0:1", "myo0_ss0_n=gpio0:0"])
    assert p.assign["myo0_mosi"] == ("gpio0", 3)
    assert p.move_report() == ["--pin myo0_sck=gpio0:1 displaced myo0_mosi: GPIO0[1] -> GPIO0[3]"]


def test_override_never_rewires_the_rmii_breakout():
    # the issue: with --ethernet, myo0_sck=gpio1:0 shifted the whole PHY, eth_rst_n to GPIO0[0]
    with pytest.raises(PinError, match=r"--pin myo0_sck=gpio1:0: GPIO1\[0\] carries eth_ref_clk "
                                       r"of the RMII PHY breakout"):
        plan_pins(1, 3, ethernet=True, overrides=["myo0_sck=gpio1:0"])
    p = plan_pins(1, 3, ethernet=True, overrides=["myo0_sck=gpio1:20"])
    assert [p.assign[f"eth_{s}"] for s in ("ref_clk", "rst_n")] == [("gpio1", 0), ("gpio1", 9)]
    assert p.assign["myo0_sck"] == ("gpio1", 20) and p.moves == []
    # the PHY's own pins may move when the user rewires the breakout
    p = plan_pins(1, 3, ethernet=True, overrides=["eth_rst_n=gpio1:10"])
    assert p.assign["eth_rst_n"] == ("gpio1", 10) and p.assign["eth_mdio"] == ("gpio1", 8)


def test_full_headers_rotate_through_the_vacated_pins():
    """Each override vacates a pin, so a displaced signal always has one, even with all 72
    pins in use."""
    p = plan_pins(4, 6, sensors=25, ethernet=True, overrides=["myo0_sck=gpio0:1",
                                                              "myo0_miso=gpio0:0"])
    assert len(set(p.assign.values())) == 72
    assert (p.assign["myo0_sck"], p.assign["myo0_miso"], p.assign["myo0_mosi"]) == \
        (("gpio0", 1), ("gpio0", 0), ("gpio0", 2))
    assert p.move_report() == ["--pin myo0_sck=gpio0:1 displaced myo0_mosi: GPIO0[1] -> GPIO0[2]"]


def test_connector_pins_skip_power():
    assert [connector_pin(i) for i in (0, 9, 10, 25, 26, 35)] == [1, 10, 13, 28, 31, 40]
    assert len({connector_pin(i) for i in range(36)} | set(POWER_PINS)) == 40
    md = plan_pins(1, 1, ethernet=True).markdown([("serial_tx", "Arduino", "AH9", "UART")])
    assert "| myo0_miso | GPIO0[2] | JP1 pin 3 | W12 | weak pull-up |" in md
    assert "| eth_rst_n | GPIO1[9] | JP7 pin 10 | AH27 |  |" in md
    assert "| 5 V | - | JP7 pin 11 | - | power |" in md and "| serial_tx | - | Arduino | AH9 | UART |" in md


def test_host_port_phy_after_the_first_one():
    """The MN's host port (issue 15): a second RMII PHY on GPIO_1[10..19], the other signals
    where they were without it; what overflows GPIO_0 continues after both PHYs."""
    kw = dict(spi_buses=2, boards_per_bus=3, sensors=8, ethernet=True, esp_bridge=True)
    without, p = plan_pins(**kw), plan_pins(**kw, host_ethernet=True)
    assert p.has_host_ethernet and not without.has_host_ethernet
    assert p.assign["hosteth_ref_clk"] == ("gpio1", 10) and p.assign["hosteth_rst_n"] == ("gpio1", 19)
    assert {s: l for s, l in p.assign.items() if not s.startswith("hosteth_")} == without.assign
    res = dict((name, subs) for name, _, subs in p.resources())
    assert dict(res["rmii_hosteth"])["tx_data"] == [HEADERS["gpio1"][15], HEADERS["gpio1"][16]]
    full = plan_pins(4, 6, sensors=15, ethernet=True, host_ethernet=True)
    assert len(set(full.assign.values())) == 72 and full.assign["lh_uart_tx"] == ("gpio1", 35)
    assert full.assign["lh_sensor0"] == ("gpio1", 20)      # the first pin after the host PHY
    with pytest.raises(PinError, match=r"need 73 header pins .* \(20 RMII, "):
        plan_pins(4, 6, sensors=16, ethernet=True, host_ethernet=True)
    md = p.markdown()
    assert "| hosteth_ref_clk | GPIO1[10] | JP7 pin 13 | AG25 |  |" in md


def test_host_port_phy_needs_the_first_and_keeps_its_pins():
    with pytest.raises(PinError, match=r"host port's RMII PHY \(host_ethernet\) .* needs the "
                                       r"first one"):
        plan_pins(1, 1, host_ethernet=True)
    with pytest.raises(PinError, match=r"--pin myo0_sck=gpio1:19: GPIO1\[19\] carries "
                                       r"hosteth_rst_n of the host port's RMII PHY breakout"):
        plan_pins(1, 1, ethernet=True, host_ethernet=True, overrides=["myo0_sck=gpio1:19"])
    p = plan_pins(1, 1, ethernet=True, host_ethernet=True, overrides=["hosteth_rst_n=gpio1:30"])
    assert p.assign["hosteth_rst_n"] == ("gpio1", 30) and p.moves == []
