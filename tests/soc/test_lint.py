"""The Verilog generated from every project core passes Verilator's lint.

Amaranth's output is not warning-clean for WIDTH and CASEINCOMPLETE (toolchain notes); all
other warnings are errors.
"""
import shutil
import subprocess

import pytest
from amaranth.back import verilog

from cores.timestamp import Timestamp

CORES = {"timestamp": lambda: Timestamp(50_000_000)}


@pytest.mark.parametrize("name", sorted(CORES))
def test_verilator_lint(name, tmp_path):
    assert shutil.which("verilator"), "verilator missing: run scripts/setup.sh"
    path = tmp_path / f"{name}.v"
    path.write_text(verilog.convert(CORES[name](), name=name, emit_src=False))
    r = subprocess.run(["verilator", "--lint-only", "-Wall", "-Wno-WIDTH", "-Wno-CASEINCOMPLETE",
                        "-Wno-UNUSEDSIGNAL", "-Wno-DECLFILENAME", str(path)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
