"""The Verilator SoC boots the firmware and answers on the console.

The console is reached over TCP through pyserial's socket:// handler, the transport of
`litex_term socket://...`; one test drives litex_term itself with pexpect.
"""
import os
import re
import shutil
import time

import pexpect

from .conftest import free_port


def test_boot_reaches_prompt_and_commands_run(console):
    out = console.command("version")
    assert "ident: Roboy SoC (Verilator sim)" in out
    assert "cpu: VexRiscv @ 50000000 Hz" in out
    names = re.findall(r"^(\w+)\s", console.command("help"), re.M)
    assert {"help", "version", "uptime", "regs"} <= set(names)
    assert "error: unknown command 'frobnicate'" in console.command("frobnicate")


def test_uptime_counts_50mhz_cycles(console):
    def cycles():
        m = re.search(r"uptime: (\d+)\.(\d{3}) s \((\d+) cycles\)", console.command("uptime"))
        assert m, "uptime output not understood"
        s, ms, c = int(m.group(1)), int(m.group(2)), int(m.group(3))
        assert s * 1000 + ms == c // 50_000           # ms derived from cycles at 50 MHz
        return c
    a = cycles()
    b = cycles()
    assert b > a + 1000                               # the CPU ran in between


def test_regs_reads_live_hardware(console):
    console.command("uptime")                         # latches the counter into value
    out = console.command("regs timestamp")
    assert re.search(r"timestamp_clk_hz\s+ro 0x02faf080", out)          # 50 000 000
    first = int(re.search(r"timestamp_value\s+ro 0x([0-9a-f]{16})", out).group(1), 16)
    console.command("uptime")
    out2 = console.command("regs timestamp_v")
    second = int(re.search(r"timestamp_value\s+ro 0x([0-9a-f]{16})", out2).group(1), 16)
    assert second > first > 0
    assert "no register starts with 'nothing'" in console.command("regs nothing")


def test_litex_term_session(sim_build, tmp_path):
    from targets import sim
    term = shutil.which("litex_term")
    assert term, "litex_term missing from the venv"
    port = free_port()
    proc = sim.run(sim_build, uart_port=port, workdir=tmp_path / "run",
                   stdout=open(os.devnull, "w"))
    try:
        time.sleep(0.5)
        child = pexpect.spawn(term, [f"socket://127.0.0.1:{port}"], timeout=20)
        for _ in range(20):
            child.send("\r")
            if child.expect([r"roboy> ", pexpect.TIMEOUT], timeout=1) == 0:
                break
        child.send("version\r")
        child.expect(r"VexRiscv @ 50000000 Hz")
        child.expect(r"roboy> ")
        child.terminate(force=True)
    finally:
        proc.terminate()
        proc.wait(5)
