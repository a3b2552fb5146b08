"""The RegisterMap is the one contract: ports, resets, docs and C header all come from it."""
from amaranth.back import verilog

from cores.myocontrol import MyoControl, regmap
from cores.myocontrol import gendoc


def test_regmap_counts_and_ports():
    mc = MyoControl(2, 3)
    names = [r.name for r in mc.regmap]
    assert sum(n.startswith("ctrl") for n in names) == 6
    assert sum(n.startswith("bus_rate") for n in names) == 2
    assert all(r.width <= 32 for r in mc.regmap), "every register fits one 32-bit CSR word"
    v = verilog.convert(mc, name="myocontrol")
    for r in mc.regmap:
        assert f"csr__{r.name};" in v or f"csr__{r.name} " in v or f"csr__{r.name}," in v
    for b in range(2):
        for pin in ("sck", "mosi", "miso", "ss_n"):
            assert f"spi{b}__{pin}" in v
    assert "csr__setpoint5_stb" in v and "csr__wd_kick_stb" in v


def test_resets_follow_parameters():
    mc = MyoControl(1, 2, sck_freq=2e6, ss_gap=60, out_limit=1000)
    verilog.convert(mc)
    rm = mc.regmap
    t = rm["spi_timing"]
    assert t.reset == 25 | (60 << 8)
    assert rm["out_lim1"].reset == 1000 | (((-1000) & 0xFFFF) << 16)


def test_doc_table_is_generated_and_current():
    text = open(gendoc.DOC).read()
    assert gendoc.render(text) == text, "run python -m cores.myocontrol.gendoc"
    assert "| ctrl0 |" in text and "position=0" in text


def test_c_header_has_modes():
    h = regmap(1, 1).c_header()
    assert "#define MYOCONTROL_CTRL0_MODE_PWM 3" in h
    assert "#define MYOCONTROL_CONTROL_SAFE_STATE_HOLD 1" in h
