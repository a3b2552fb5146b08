"""DE10-Nano header pin plan: allocation, capacity and conflicts."""
import pytest

from soc.pins import PinError, plan_pins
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


def test_override_moves_a_signal_and_frees_its_pin():
    p = plan_pins(1, 1, overrides=["myo0_sck=gpio1:35"])
    assert p.assign["myo0_sck"] == ("gpio1", 35)
    assert p.assign["myo0_mosi"] == ("gpio0", 0)
