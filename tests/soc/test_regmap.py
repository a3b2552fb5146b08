"""RegisterMap: validation, packing shared by Amaranth and LiteX, generated C and docs."""
import pytest
from amaranth import Module
from amaranth.lib import wiring
from amaranth.lib.wiring import In
from amaranth.sim import Simulator

from cores.regmap import Field, Reg, RegisterMap


def test_rejects_bad_definitions():
    with pytest.raises(ValueError, match="'Kp'"):
        Reg.simple("Kp", "rw", 16)
    with pytest.raises(ValueError, match="access 'wo'"):
        Reg.simple("kp", "wo", 16)
    with pytest.raises(ValueError, match="strobe needs access 'rw'"):
        Reg.simple("st", "ro", 1, strobe=True)
    with pytest.raises(ValueError, match="reset 300 does not fit 8 bits"):
        Reg.simple("x", "rw", 8, reset=300)
    with pytest.raises(ValueError, match=r"duplicate registers \['a'\]"):
        RegisterMap("m", [Reg.simple("a", "rw", 1), Reg.simple("a", "ro", 1)])
    with pytest.raises(ValueError, match="count 0"):
        RegisterMap("m", [(Reg.simple("a", "rw", 1), 0)])
    with pytest.raises(ValueError, match="65 bits exceed 64"):
        Reg("w", "ro", (Field("a", 64), Field("b", 1)))


def test_replicated_registers_and_packing():
    m = RegisterMap("motor", [(Reg("ctl", "rw", (Field("mode", 2, values={"pos": 0, "vel": 1}),
                                                  Field("enable", 1, reset=1))), 3)])
    assert [r.name for r in m] == ["ctl0", "ctl1", "ctl2"]
    assert m["ctl1"].offsets()[1][1] == 2          # enable at bit 2, after the 2-bit mode
    assert m["ctl1"].reset == 0b100
    h = m.c_header()
    assert "#define MOTOR_CTL2_MODE_VEL 1" in h and "#define MOTOR_CTL0_WIDTH 3" in h
    md = m.markdown(addresses={"motor_ctl0": 0xF0000800})
    assert "| ctl0 | 0xf0000800 | rw | 1:0 | mode |" in md
    assert "| ctl1 | ? |" in md


def test_signature_drives_fields_from_bit0():
    """A field layout packs like LiteX's CSRField: the first field at bit 0."""
    regs = RegisterMap("t", [Reg("cfg", "rw", (Field("lo", 3), Field("hi", 5))),
                             Reg("st", "ro", (Field("a", 4), Field("b", 4)))])

    class Echo(wiring.Component):
        csr: In(regs.signature())

        def elaborate(self, platform):
            m = Module()
            m.d.comb += [self.csr.st.a.eq(self.csr.cfg.hi[:4]), self.csr.st.b.eq(self.csr.cfg.lo)]
            return m

    dut = Echo()
    sim = Simulator(dut)

    async def bench(ctx):
        ctx.set(dut.csr.cfg.as_value(), (0b10110 << 3) | 0b101)
        assert ctx.get(dut.csr.st.as_value()) == (0b101 << 4) | 0b0110

    sim.add_testbench(bench)
    sim.run()
