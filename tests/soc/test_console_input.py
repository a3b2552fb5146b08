"""Console input in the Verilator SoC: every numeric argument is range-checked against the
register field it goes into (values read back through `regs`), an error is said in exactly one
line naming the argument and the allowed range, a refused command writes nothing, and long
commands stop on any key (Ctrl-C, 0x03, is what litex_term sends)."""
import re
import time

import pytest

from soc.console import _ANSI, PROMPT, SimConsole

from .conftest import free_port

CLK_HZ = 50_000_000
INT32 = "-2147483648..2147483647"


@pytest.fixture(scope="module")
def con(sim_build):
    # one model for the module: every test reads back what it needs, so order does not matter
    with SimConsole(sim_build, port=free_port()) as c:
        yield c


def reg(con, name):
    """Value of CSR ``name`` (exact name) as read live by the firmware's `regs`."""
    m = re.search(rf"^0x[0-9a-f]+ {name}\s+r[ow] 0x([0-9a-f]+)$", con.command(f"regs {name}"), re.M)
    assert m, f"register {name} not listed"
    return int(m.group(1), 16)


def raw(con, data, timeout=15.0):
    """Send bytes as typed (paced: the UART's receive FIFO drops what the echo cannot keep up
    with); return the text the shell printed up to and with its next prompt."""
    con.port.reset_input_buffer()
    for i in range(0, len(data), 8):
        con.port.write(data[i:i + 8])
        time.sleep(0.02)
    return _clean(con.read_until_prompt(timeout))


def _clean(b):
    return _ANSI.sub(b"", b).replace(b"\r", b"").decode(errors="replace")


def wait_for(con, pattern, timeout=15.0):
    buf = b""
    deadline = time.time() + timeout
    while pattern not in buf:
        assert time.time() < deadline, f"{pattern!r} not seen; got {buf[-300:]!r}"
        buf += con.port.read(4096)
    return buf


@pytest.mark.parametrize("cmd, error, register", [
    ("motor 0 sp 99999999999999", f"setpoint '99999999999999' is not in {INT32}", "setpoint0"),
    ("motor 0 sp 2147483648", f"setpoint '2147483648' is not in {INT32}", "setpoint0"),
    ("motor 0 sp 12abc", f"setpoint '12abc' is not in {INT32}", "setpoint0"),
    ("motor 0 sp 0x", f"setpoint '0x' is not in {INT32}", "setpoint0"),
    ("motor 0 sp -", f"setpoint '-' is not in {INT32}", "setpoint0"),
    ("motor 0 deadband -3", "deadband '-3' is not in 0..65535", "ctrl0"),
    ("motor 0 deadband 65536", "deadband '65536' is not in 0..65535", "ctrl0"),
    ("motor 0 limits 5000 99999999", "integral limit '99999999' is not in 0..32767", "int_lim0"),
    ("motor 0 limits 5000 -1", "integral limit '-1' is not in 0..32767", "int_lim0"),
    ("motor 0 limits -4000", "output limit '-4000' is not in 0..32767", "out_lim0"),
    ("motor 0 limits 40000", "output limit '40000' is not in 0..32767", "out_lim0"),
    ("motor 0 gains 40000 0 0", "kp '40000' is not in -32768..32767", "gain_pi0"),
    ("motor 0 gains 1 2 3 -32769", "kff '-32769' is not in -32768..32767", "gain_dff0"),
    ("motor 1 gains 1 x 3", "ki 'x' is not in -32768..32767", "gain_pi1"),
    ("myo period -5", "period (Hz, 0 = free-running) '-5' is not in 0..50000000", "cycle_period"),
    ("myo period 50000001", "period (Hz, 0 = free-running) '50000001' is not in 0..50000000",
     "cycle_period"),
    ("myo wd abc", "timeout (ms, 0 = off) 'abc' is not in 0..85899", "wd_timeout"),
    ("myo wd 85900", "timeout (ms, 0 = off) '85900' is not in 0..85899", "wd_timeout"),
    ("myo wd -1", "timeout (ms, 0 = off) '-1' is not in 0..85899", "wd_timeout"),
    # the safe state is checked before the timeout is written
    ("myo wd 10 never", "safe state 'never' is not zero or hold", "wd_timeout"),
    ("step 0 99999999999 100 10", f"target '99999999999' is not in {INT32}", "setpoint0"),
    ("motor 0 sp 010x", f"setpoint '010x' is not in {INT32}", "setpoint0"),
])
def test_out_of_range_argument_is_one_line_and_changes_nothing(con, cmd, error, register):
    # a known, in-range configuration to compare against
    for setup in ("motor 0 sp 1234", "motor 0 deadband 7", "motor 0 limits 3000 2000",
                  "motor 0 gains 5 6 7 8", "motor 1 gains 9 10 11", "myo period 0", "myo wd 0"):
        assert con.command(setup) == "", setup
    before = reg(con, f"myocontrol_{register}")
    assert con.command(cmd) == f"error: {error}\n"        # exactly one line, no "failed"
    assert reg(con, f"myocontrol_{register}") == before


def test_boundaries_are_accepted_and_stored_exactly(con):
    def ok(cmd):
        assert con.command(cmd) == "", cmd
    ok("motor 0 sp 2147483647")
    assert reg(con, "myocontrol_setpoint0") == 0x7FFFFFFF
    ok("motor 0 sp -2147483648")
    assert reg(con, "myocontrol_setpoint0") == 0x80000000
    ok("motor 0 sp 0x10")
    assert reg(con, "myocontrol_setpoint0") == 16
    ok("motor 0 sp 010")                                   # decimal, not octal
    assert reg(con, "myocontrol_setpoint0") == 10
    ok("motor 0 deadband 65535")
    assert (reg(con, "myocontrol_ctrl0") >> 3) & 0xFFFF == 65535
    ok("motor 0 limits 32767 3000")
    assert reg(con, "myocontrol_out_lim0") == (0x8001 << 16) | 32767
    assert reg(con, "myocontrol_int_lim0") == ((-3000 & 0xFFFF) << 16) | 3000
    ok("motor 0 limits 4000")                              # integral = output limit
    assert reg(con, "myocontrol_int_lim0") == ((-4000 & 0xFFFF) << 16) | 4000
    ok("motor 0 gains -32768 32767 3 -32768")
    assert reg(con, "myocontrol_gain_pi0") == (32767 << 16) | 0x8000
    assert reg(con, "myocontrol_gain_dff0") == (0x8000 << 16) | 3
    ok("myo period 50000000")
    assert reg(con, "myocontrol_cycle_period") == 1
    ok("myo period 1000")
    assert reg(con, "myocontrol_cycle_period") == CLK_HZ // 1000
    ok("myo period 0")
    ok("myo wd 85899 hold")
    assert reg(con, "myocontrol_wd_timeout") == 85899 * (CLK_HZ // 1000)
    ok("myo wd 0 zero")
    assert reg(con, "myocontrol_wd_timeout") == 0


@pytest.mark.parametrize("cmd, error", [
    ("motor 7 on", "error: motor '7' is not in 0..1"),
    ("motor -1 on", "error: motor '-1' is not in 0..1"),
    ("motor 4294967296 on", "error: motor '4294967296' is not in 0..1"),
    ("motor 0 mode flying", "error: unknown mode 'flying' (position, velocity, displacement, pwm)"),
    ("motor 0 on 5", "error: bad 'motor on' arguments (try 'motor')"),
    ("motor 0 sp", "error: bad 'motor sp' arguments (try 'motor')"),
    ("step 0 100 100 0", "error: sample interval (ms) '0' is not in 1..3600000"),
    ("step 0 100 3600001 10", "error: duration (ms) '3600001' is not in 0..3600000"),
    ("step 2 100 100 10", "error: motor '2' is not in 0..1"),
    ("step 0", "usage: step <m> <target> <duration ms> <sample ms>"),
    ("simboard 5 plug", "error: motor '5' is not in 0..1"),
    ("lh table 0", "error: lh table duration (ms) '0' is not in 1..600000"),
    ("lh table 600001", "error: lh table duration (ms) '600001' is not in 1..600000"),
    ("lh hits 0", "error: lh hits count '0' is not in 1..100000"),
    ("lh hits -1", "error: lh hits count '-1' is not in 1..100000"),
    ("lh src 9", "error: OOTX source '9' is not 'any' or a sensor 0..7"),
    ("lh src -4294967295", "error: OOTX source '-4294967295' is not 'any' or a sensor 0..7"),
    ("myo wd", "usage: myo | myo period <Hz> | myo wd <ms> [zero|hold]"),
    ("uptime now", "error: uptime takes no arguments"),
    ("version 2", "error: version takes no arguments"),
    ("motors 0", "error: motors takes no arguments (set one with 'motor')"),
    ("regs nothing", "error: no register starts with 'nothing'"),
    ("regs a b", "usage: regs [prefix]"),
    ("help me", "error: help takes no arguments"),
])
def test_error_is_said_once(con, cmd, error):
    assert con.command(cmd) == error + "\n"


def test_lh_src_refusal_keeps_the_source(con):
    assert con.command("lh src 2") == ""
    before = reg(con, "lighthouse_ctrl")
    # strtoul would wrap "-4294967295" to 1 and select sensor 1
    assert "error" in con.command("lh src -4294967295")
    assert reg(con, "lighthouse_ctrl") == before
    assert con.command("lh src any") == ""


def test_ctrl_c_stops_lh_table(con):
    # 3000 ms of model time is ~270 s of wall time at the model's ~0.55 M cycles/s
    con.port.reset_input_buffer()
    con.port.write(b"lh table 3000\r")
    wait_for(con, b"lh table 3000\n")
    time.sleep(0.5)
    t0 = time.time()
    con.port.write(b"\x03")
    out = _clean(con.read_until_prompt(timeout=10))
    assert time.time() - t0 < 10
    m = re.search(r"^lh table: aborted by a key after (\d+) of 3000 ms$", out, re.M)
    assert m, out
    assert int(m.group(1)) < 1000
    assert "locked" not in out and "error" not in out      # one line, no table
    assert con.command("uptime").startswith("uptime: ")     # the key was consumed, shell fine


def test_any_key_stops_step_and_keeps_the_setpoint(con):
    assert con.command("motor 1 sp 0") == ""
    con.port.reset_input_buffer()
    con.port.write(b"step 1 321 3000 100\r")
    wait_for(con, b"t_ms position\n")
    time.sleep(0.5)
    con.port.write(b"q")
    out = _clean(con.read_until_prompt(timeout=10))
    m = re.search(r"^step: aborted by a key at (\d+) ms \(setpoint stays 321\)$", out, re.M)
    assert m, out
    assert int(m.group(1)) < 1000
    samples = [l for l in out.splitlines() if re.fullmatch(r"\d+ -?\d+", l)]
    assert len(samples) < 10                               # stopped long before 31 samples
    assert reg(con, "myocontrol_setpoint1") == 321


def test_crlf_line_end_does_not_abort(con):
    # the LF of a CR LF is the end of the command's own line, not a key pressed during it
    out = raw(con, b"lh table 20\r\n", timeout=60)
    out = out[out.index("lh table 20\n"):]             # from the echo on (skips stale prompts)
    assert "aborted" not in out
    assert re.search(r"^locked \d", out, re.M), out
    assert out.count(PROMPT.decode()) == 1                # the LF ran no second, empty line
    time.sleep(0.5)
    assert con.port.read(4096).count(PROMPT) == 0


def test_lh_hits_first_column_is_labelled(con):
    out = con.command("lh hits 2", timeout=60)
    assert out.splitlines()[0] == "t_cycles hit (sensor, station, axis, validity, angle)"


def test_ctrl_c_drops_the_typed_line(con):
    assert con.command("motor 0 sp 55") == ""
    out = raw(con, b"motor 0 sp 77\x03\r")
    assert "^C" in out and "error" not in out
    assert reg(con, "myocontrol_setpoint0") == 55


def test_overlong_line_is_refused_not_run_truncated(con):
    assert con.command("motor 0 sp 55") == ""
    line = b"motor 0 sp 10".ljust(127) + b"99"      # 129 characters: truncated it reads sp 10
    out = raw(con, line + b"\r")
    assert "error: line longer than 127 characters, not run\n" in out
    assert reg(con, "myocontrol_setpoint0") == 55
