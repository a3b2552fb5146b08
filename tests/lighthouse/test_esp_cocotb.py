"""ESP8266 SPI bridge against an independent SPI slave (cocotbext-spi's SpiSlaveBase) under
cocotb 1.9 + Icarus: 34-byte mode-0 transfers, MOSI stable around every rising SCK edge."""
import os
import shutil

import pytest
from amaranth import *
from amaranth.back import verilog
from amaranth.lib import memory

from cores.lighthouse.esp import EspSpiBridge

pytestmark = pytest.mark.skipif(shutil.which("iverilog") is None, reason="needs Icarus")

WORDS = [0x12345678 + 0x01010101 * i for i in range(11)]        # 11 sensors: 2 transfers


class _Top(Elaboratable):
    def __init__(self):
        self.bridge = EspSpiBridge(len(WORDS), half=3, gap=20)
        self.trigger = Signal(name="trigger")
        self.sck, self.mosi, self.cs_n = Signal(name="sck"), Signal(name="mosi"), Signal(name="cs_n")

    def elaborate(self, platform):
        m = Module()
        m.submodules.b = b = self.bridge
        m.submodules.mem = mem = memory.Memory(shape=32, depth=len(WORDS), init=WORDS)
        rp = mem.read_port(transparent_for=())
        m.d.comb += [rp.addr.eq(b.rd_addr), b.rd_data.eq(rp.data), b.enable.eq(1),
                     b.trigger.eq(self.trigger), self.sck.eq(b.sck), self.mosi.eq(b.mosi),
                     self.cs_n.eq(b.cs_n)]
        return m


def test_esp_transfers_with_cocotbext_spi_slave(tmp_path):
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")           # "runners are experimental"
        from cocotb.runner import get_runner
    top = _Top()
    v = verilog.convert(top, name="esp_top", ports=[top.trigger, top.sck, top.mosi, top.cs_n])
    # the slave model drives a MISO line that the write-only master does not have
    v += """
module esp_tb(input clk, input rst, input trigger, input miso,
              output sck, output mosi, output cs_n);
  esp_top u(.clk(clk), .rst(rst), .trigger(trigger), .sck(sck), .mosi(mosi), .cs_n(cs_n));
endmodule
"""
    src = tmp_path / "esp_top.v"
    src.write_text(v)
    runner = get_runner("icarus")
    runner.build(sources=[src], hdl_toplevel="esp_tb", build_dir=tmp_path / "b",
                 timescale=("1ns", "1ps"),
                 build_args=["-g2005"])   # Icarus 11: Yosys-style always @* stays X under -g2012
    here = os.path.dirname(os.path.abspath(__file__))
    env = {"ESP_WORDS": ",".join(map(str, WORDS)),
           "PYTHONPATH": os.pathsep.join([here] + os.environ.get("PYTHONPATH", "").split(os.pathsep))}
    xml = runner.test(hdl_toplevel="esp_tb", test_module="esp_cocotb_bench",
                      test_dir=tmp_path, build_dir=tmp_path / "b", extra_env=env)
    text = open(xml).read()
    assert "failure" not in text and 'name="esp_bridge_sends_34_byte_transfers"' in text
