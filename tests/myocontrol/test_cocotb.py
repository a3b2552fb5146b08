"""Runs cocotb_myoboard.py (cocotb 1.9 + Icarus) on amaranth.back.verilog output."""
import json
import os
import shutil

import pytest
from amaranth.back import verilog

from cores.myocontrol import MyoControl

HERE = os.path.dirname(__file__)


@pytest.mark.filterwarnings("ignore:Python runners")
@pytest.mark.skipif(shutil.which("iverilog") is None, reason="iverilog not installed")
def test_cocotb_spi_peer(tmp_path):
    from cocotb.runner import get_runner
    src = tmp_path / "myocontrol.v"
    dut = MyoControl(1, 1)
    src.write_text(verilog.convert(dut, name="myocontrol"))
    resets = {r.name: r.reset for r in dut.regmap if r.access == "rw"}
    resets.update({f"{r.name}_stb": 0 for r in dut.regmap if r.strobe})
    shutil.copy(os.path.join(HERE, "cocotb_myoboard.py"), tmp_path)
    runner = get_runner("icarus")
    runner.build(verilog_sources=[str(src)], hdl_toplevel="myocontrol", build_dir=str(tmp_path),
                 timescale=("1ns", "1ps"),
                 # Yosys-style "always @*" blocks misbehave under -g2012 in Icarus 11
                 build_args=["-g2005"])
    results = runner.test(hdl_toplevel="myocontrol", test_module="cocotb_myoboard",
                          # test_dir gets the results file: keep it out of the source tree
                          test_dir=str(tmp_path), build_dir=str(tmp_path),
                          extra_env={"MYO_RW_RESETS": json.dumps(resets)})
    from cocotb.runner import get_results
    total, failed = get_results(results)
    assert total == 1 and failed == 0
