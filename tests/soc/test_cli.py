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
