"""cocotb testbench for test_esp_cocotb.py (not collected by pytest: no test_ prefix)."""
import os

import cocotb
from cocotb.clock import Clock
from cocotb.triggers import RisingEdge, Timer, Edge
from cocotbext.spi import SpiBus, SpiConfig, SpiSlaveBase


class Esp8266Slave(SpiSlaveBase):
    """ESP8266 hardware SPI slave as seen on the wire: each CS-low frame of 34 bytes."""

    def __init__(self, bus):
        self._config = SpiConfig(word_width=8, cpol=False, cpha=False, msb_first=True,
                                 cs_active_low=True)
        self.frames = []
        super().__init__(bus)

    async def _transaction(self, frame_start, frame_end):
        await frame_start
        self.idle.clear()
        bits = await self._shift(34 * 8)
        await frame_end
        self.frames.append(bits.to_bytes(34, "big"))
        self.idle.set()


@cocotb.test()
async def esp_bridge_sends_34_byte_transfers(dut):
    words = [int(x) for x in os.environ["ESP_WORDS"].split(",")]
    cocotb.start_soon(Clock(dut.clk, 20, units="ns").start())
    bus = SpiBus(entity=dut, sclk_name="sck", mosi_name="mosi", miso_name="miso", cs_name="cs_n")
    slave = Esp8266Slave(bus)
    violations = []

    async def mode0_monitor():
        # mode 0: SCK idles low; MOSI must not change while SCK is high
        while True:
            await Edge(dut.mosi)
            if dut.sck.value == 1 and dut.cs_n.value == 0:
                violations.append("MOSI changed while SCK high")

    cocotb.start_soon(mode0_monitor())
    dut.rst.value = 1
    dut.trigger.value = 0
    await Timer(100, units="ns")
    dut.rst.value = 0
    await RisingEdge(dut.clk)
    assert dut.cs_n.value == 1 and dut.sck.value == 0
    dut.trigger.value = 1
    await RisingEdge(dut.clk)
    dut.trigger.value = 0
    await Timer(100, units="us")
    assert not violations, violations
    assert len(slave.frames) == 2
    padded = words + [0] * (16 - len(words))
    for t, f in enumerate(slave.frames):
        assert f[:2] == b"\x02\x00"
        body = b"".join(w.to_bytes(4, "little") for w in padded[8 * t:8 * t + 8])
        assert f[2:] == body, (t, f.hex())
