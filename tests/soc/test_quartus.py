"""soc/quartus.py without a build: the RMII figures, their validation and the .sdc of a
build without Ethernet."""
import pytest

from soc.quartus import (DP83848, RX_CAPTURE, RmiiTiming, qsf_commands, rmii_budget, rx_capture,
                         sdc_commands, top_ports)


def test_rmii_timing_rejects_bad_figures():
    with pytest.raises(ValueError, match=r"RmiiTiming.phy_tsu = -1: must be in 0..20.0 ns"):
        RmiiTiming(2, 14, -1, 2, 0.1, 1, 2, 5)
    with pytest.raises(ValueError, match="phy_tco_min 15 > phy_tco_max 14"):
        RmiiTiming(15, 14, 4, 2, 0.1, 1, 2, 5)


def test_rmii_budget_of_the_dp83848_figures():
    """Half-period capture with the inverted forwarded clock (LiteEth's DDIO): TX has margin,
    RX does not with the datasheet's worst case (14 ns + 5 ns forwarding + 1 ns trace =
    a whole period), documented in docs/soc.md."""
    b = rmii_budget(DP83848)
    # TX: X1 rises 10 + 2 ns after the launch; 1 ns trace, 4 ns setup -> 7 ns.
    # hold: the next launch is 20 - (10 + 5) = 5 ns after the latest X1, + 0.1 - 2 -> 3.1 ns
    assert b == {"rx_window": pytest.approx(-5.9), "tx_setup": 7.0, "tx_hold": pytest.approx(3.1)}
    # a PHY with 8 ns max output delay: stable 24..34.1 ns, the sys edge at 40 is 5.9 ns too late
    fast = RmiiTiming(2, 8, 4, 2, 0.1, 1, 2, 5)
    assert rmii_budget(fast)["rx_window"] == pytest.approx(-5.9)
    # ...and with 2 ns max (stable 18..34.1 ns) the edge at 20 ns has 2 ns setup margin
    assert rmii_budget(RmiiTiming(0, 2, 4, 2, 0.1, 1, 2, 5))["rx_window"] == pytest.approx(2.0)


def test_rx_captured_at_the_window_centre():
    """The board's RX capture clock (a PLL output) samples at the centre of the window no sys
    edge is in: 30..34.1 ns after the launching sys edge -> 32.05 ns = 12.05 ns after a sys
    rising edge, +-2.05 ns, the second capture edge after the PHY's clock edge at 10 ns."""
    assert RX_CAPTURE == rx_capture(DP83848) == {"capture_ns": 12.05, "phase_deg": 216.9,
                                                 "multicycle": 2, "setup": 2.05, "hold": 2.05}
    # a faster PHY (tco 2..8 ns) at the board's fixed point: 8.05 ns setup, the same hold
    fast = RmiiTiming(2, 8, 4, 2, 0.1, 1, 2, 5)
    assert rx_capture(fast, 12.05) == {"capture_ns": 12.05, "phase_deg": 216.9,
                                       "multicycle": 2, "setup": 8.05, "hold": 2.05}
    # tco 0..2 ns: stable 18..32.1 ns, centre 25.05 = the first capture edge after the launch
    assert rx_capture(RmiiTiming(0, 2, 4, 2, 0.1, 1, 2, 5))["multicycle"] == 1
    with pytest.raises(ValueError, match=r"no capture edge at 0.0 ns .* window 30.000..34.100"):
        rx_capture(DP83848, 0.0)                  # = sampling on sys rising: the old design
    slow = RmiiTiming(2, 19, 4, 2, 0.1, 1, 2, 5)  # valid 35..34.1: never
    with pytest.raises(ValueError, match=r"never stable .* window is -0.900 ns"):
        rx_capture(slow)
    assert qsf_commands(["rmii_eth"])[1:] == [
        "set_instance_assignment -name FAST_INPUT_REGISTER ON -to rmii_eth_crs_dv",
        "set_instance_assignment -name FAST_INPUT_REGISTER ON -to rmii_eth_rx_data[*]"]


def test_sdc_without_ethernet():
    v = ("module t(\n    input  wire          clk50,\n    input  wire    [3:0] lighthouse_sensors,\n"
         "    output reg           serial_tx,\n    inout  wire          x_mdio\n);\n")
    ports = top_ports(v)
    assert ports == {"in": ["clk50", "lighthouse_sensors[*]", "x_mdio"],
                     "out": ["serial_tx", "x_mdio"]}
    sdc = "\n".join(sdc_commands([], ports["in"], ports["out"]))
    assert "rmii" not in sdc
    assert "set_clock_groups -asynchronous -group [get_clocks {clk50}] -group [get_clocks {sys_clk}]" in sdc
    assert "set_false_path -from [get_ports {lighthouse_sensors[*] x_mdio}]" in sdc
    assert "set_false_path -to [get_ports {serial_tx x_mdio}]" in sdc


def test_sdc_refuses_an_unknown_rmii_phy():
    with pytest.raises(ValueError, match="unknown RMII PHY 'rmii_x' \\(have rmii_eth, rmii_hosteth\\)"):
        sdc_commands(["rmii_x"], [], [])
