"""Verilator lint of the generated Verilog (MyoControl and the virtual board bus).

Flags: ``-Wall -Wno-WIDTH -Wno-CASEINCOMPLETE`` (toolchain.md: harmless in Amaranth output).
Besides those, Amaranth's output only triggers UNUSEDSIGNAL (it keeps named wires of submodule
ports and unused bits of packed CSR ports for debugging) and DECLFILENAME (module name vs our
file name); the test asserts that nothing else appears, then that the justified subset is clean.
"""
import re
import shutil
import subprocess

import pytest
from amaranth.back import verilog

from cores.myocontrol import MyoControl
from cores.myocontrol.model import MyoBoardBus, THESIS_PLANT

BASE = ["verilator", "--lint-only", "-Wall", "-Wno-WIDTH", "-Wno-CASEINCOMPLETE"]
ACCEPTED = {"UNUSEDSIGNAL", "DECLFILENAME"}


@pytest.mark.skipif(shutil.which("verilator") is None, reason="verilator not installed")
@pytest.mark.parametrize("name,make", [
    ("myocontrol", lambda: MyoControl(2, 3)),
    ("myocontrol_2mhz", lambda: MyoControl(1, 6, sck_freq=2e6, ss_gap=60)),
    ("myoboardbus", lambda: MyoBoardBus(3, THESIS_PLANT)),
])
def test_verilator_lint(tmp_path, name, make):
    src = tmp_path / f"{name}.v"
    src.write_text(verilog.convert(make(), name=name))
    r = subprocess.run(BASE + [str(src), "--top-module", name], capture_output=True, text=True)
    kinds = set(re.findall(r"%(?:Warning|Error)-([A-Z]+)", r.stderr))
    kinds |= {"error"} if re.search(r"%Error(?!: Exiting due to \d+ warning)", r.stderr) else set()
    assert kinds <= ACCEPTED, r.stderr[:3000]
    r = subprocess.run(BASE + [f"-Wno-{k}" for k in sorted(ACCEPTED)] + [str(src), "--top-module", name],
                       capture_output=True, text=True)
    assert r.returncode == 0 and "%" not in r.stderr, r.stderr[:3000]
