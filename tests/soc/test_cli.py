"""`python -m soc`: bad options are refused with a message naming them, before any output."""
import os
import subprocess
import sys

import pytest

from soc.base import REPO


def run(*args):
    return subprocess.run([sys.executable, "-m", "soc", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=60)


def test_help_lists_the_commands():
    r = run("--help")
    assert r.returncode == 0
    for cmd in ("build", "sim", "demo", "estimate"):
        assert cmd in r.stdout


def test_unknown_target():
    r = run("build", "--target", "de0nano")
    assert r.returncode == 2 and "invalid choice: 'de0nano'" in r.stderr


@pytest.mark.parametrize("args, message", [
    (["--spi-buses", "4", "--boards-per-bus", "8", "--sensors", "40"],
     "the options need 85 header pins but the DE10-Nano's GPIO headers have 72"),
    (["--spi-buses", "1", "--pin", "myo0_sck=gpio0:3", "--pin", "myo0_miso=gpio0:3"],
     "myo0_miso and myo0_sck both assigned to GPIO0[3]"),
    (["--sensors", "65"], "--sensors must be in 0..64, not 65"),
    (["--spi-buses", "x"], "--spi-buses must be an integer, not 'x'"),
])
def test_bad_de10nano_options_generate_nothing(tmp_path, args, message):
    out = tmp_path / "b"
    r = run("build", "--target", "de10nano", "--out", str(out), *args)
    assert r.returncode != 0
    assert message in r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()


def test_pin_options_refused_for_sim(tmp_path):
    r = run("build", "--target", "sim", "--out", str(tmp_path / "s"), "--pin", "myo0_sck=gpio0:1")
    assert r.returncode != 0 and "the sim target has no board I/O" in r.stderr


def test_powerlink_options(tmp_path):
    r = run("build", "--target", "sim", "--out", str(tmp_path / "s"), "--powerlink", "cn")
    assert r.returncode != 0 and "--powerlink is for --target de10nano" in r.stderr
    assert "python -m soc plnet" in r.stderr and not (tmp_path / "s").exists()
    r = run("build", "--target", "de10nano", "--out", str(tmp_path / "d"), "--powerlink", "cnx")
    assert r.returncode == 2 and "invalid choice: 'cnx'" in r.stderr
    # the role implies the RMII PHY: its 10 pins count against the headers
    r = run("build", "--target", "de10nano", "--out", str(tmp_path / "d"), "--powerlink", "mn",
            "--spi-buses", "4", "--boards-per-bus", "6", "--sensors", "26")
    assert r.returncode != 0 and "need 73 header pins" in r.stderr and not (tmp_path / "d").exists()


def test_prebuilt_without_build(tmp_path):
    r = run("sim", "--prebuilt", "--out", str(tmp_path / "none"))
    assert r.returncode != 0 and "no Verilator model" in r.stderr


def _error_lines(stderr):
    return [ln for ln in stderr.splitlines() if "error:" in ln]


# (arguments, text the one error line must contain).  Each is refused before anything is
# generated, in seconds (the table runs without a model or firmware build).
BAD_INPUTS = [
    (["build", "--target", "de10nano", "--quartus"], "--quartus: quartus_sh is not on PATH"),
    (["build", "--target", "de10nano", "--out", "/proc/x"], "--out /proc/x: cannot create"),
    (["build", "--target", "sim", "--out", "/proc/x"], "--out /proc/x: cannot create"),
    (["plnet", "--out", "/proc/x"], "--out /proc/x: cannot create"),
    (["build", "--target", "de10nano", "--out", "{file}"], "exists and is not a folder"),
    (["build", "--target", "sim", "--baud", "9600"], "--baud sets the DE10-Nano's console UART"),
    (["build", "--target", "sim", "--quartus"], "--quartus/--no-quartus are for --target de10nano"),
    (["build", "--target", "de10nano", "--baud", "100"], "--baud must be in 9600..3000000, not 100"),
    (["build", "--target", "de10nano", "--baud", "fast"], "--baud must be an integer, not 'fast'"),
    (["build", "--target", "de10nano", "--pin", "myo0_sck"], "--pin 'myo0_sck': expected SIGNAL=HEADER:INDEX"),
    (["build", "--target", "de10nano", "--pin", "myo0_sck=gpio0:x"], "--pin 'myo0_sck=gpio0:x'"),
    (["build", "--target", "de10nano", "--pin", "myo0_sck=gpio0:-1"], "index -1 not in 0..35"),
    (["build", "--target", "de10nano", "--pin", "myo0_sck=gpio3:1"], "unknown header 'gpio3'"),
    (["build", "--target", "de10nano", "--pin", "nosuch=gpio0:1"], "no signal 'nosuch'"),
    (["build", "--target", "de10nano", "--spi-buses", "0", "--sensors", "0", "--pin",
      "myo0_sck=gpio0:1"], "no signal 'myo0_sck' in this build (it has no header signals)"),
    (["build", "--target", "de10nano", "--ethernet", "--pin", "myo0_sck=gpio1:0"],
     "--pin myo0_sck=gpio1:0: GPIO1[0] carries eth_ref_clk"),
    (["build", "--target", "de10nano", "--pin", "myo0_sck=gpio0:5", "--pin", "myo0_sck=gpio0:6"],
     "myo0_sck assigned twice"),
    (["build", "--target", "de10nano", "--esp-bridge", "--sensors", "0"], "--esp-bridge"),
    (["build", "--target", "de10nano", "--boards-per-bus", "0"], "--boards-per-bus must be in 1..16, not 0"),
    (["build", "--target", "sim", "--esp-bridge"], "the sim target has no board I/O"),
    (["sim", "--prebuilt", "--out", "{missing}"], "--prebuilt: no Verilator model"),
    (["demo", "--prebuilt", "--out", "{missing}"], "--prebuilt: no Verilator model"),
    (["plnet", "--prebuilt", "--out", "{missing}"], "--prebuilt: no plnet model"),
    (["estimate", "--out", "{missing}"], "{missing}"),
    (["sim", "--port", "80"], "--port must be in 1024..65535, not 80"),
    (["sim", "--max-cycles", "-1"], "--max-cycles must be in 0..9223372036854775808, not -1"),
    (["plnet", "--cns", "0"], "--cns must be in 1..8, not 0"),
    (["build", "--target", "de10nano", "--powerlink", "io"], "invalid choice: 'io'"),
    (["build", "--target", "de10nano", "--host-port"],
     "--host-port is the POWERLINK MN's second Ethernet port (to the PC): it needs --powerlink mn"),
    (["build", "--target", "de10nano", "--host-port", "--powerlink", "cn"],
     "it needs --powerlink mn, not cn"),
    (["build", "--target", "de10nano", "--host-port", "--powerlink", "mn", "--pin",
      "myo0_sck=gpio1:10"], "GPIO1[10] carries hosteth_ref_clk of the host port's RMII PHY"),
    (["build", "--target", "de10nano", "--host-port", "--powerlink", "mn", "--spi-buses", "4",
      "--boards-per-bus", "6", "--sensors", "16"], "need 73 header pins"),
    (["build", "--target", "sim", "--host-port"], "--host-port is for --target de10nano"),
    (["flash"], "invalid choice: 'flash'"),
]


@pytest.mark.parametrize("args, message", BAD_INPUTS, ids=[" ".join(a) for a, _ in BAD_INPUTS])
def test_bad_input_is_one_error_line(tmp_path, args, message):
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    subst = {"{file}": str(a_file), "{missing}": str(tmp_path / "missing")}
    args = [subst.get(a, a) for a in args]
    message = subst.get(message, message)
    r = run(*args)
    assert r.returncode != 0, r.stdout
    assert "Traceback" not in r.stderr + r.stdout
    lines = _error_lines(r.stderr)
    assert len(lines) == 1 and message in lines[0], r.stderr
    assert not (tmp_path / "missing").exists()


def test_pin_move_is_printed_before_the_build():
    """The displaced signal is named on stdout as soon as the plan is made (the unwritable
    --out then stops the build before anything is generated)."""
    r = run("build", "--target", "de10nano", "--out", "/proc/x", "--sensors", "2",
            "--pin", "myo0_sck=gpio0:2")
    assert r.returncode != 0 and "--out /proc/x" in r.stderr
    assert r.stdout.splitlines() == [
        "[pins] --pin myo0_sck=gpio0:2 displaced myo0_miso: GPIO0[2] -> GPIO0[0]"]
