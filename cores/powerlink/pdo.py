"""Gateware layouts of the 12-motor process data, generated from :mod:`.frames`, and the
byte-level helpers the responder and the MN cores build and parse frames with.

A :class:`~amaranth.lib.data.StructLayout` packs its fields LSB first in declaration order,
so ``Setpoints`` (480 bit) *is* the PReq payload and ``Feedback`` (1152 bit) *is* the PRes
payload read as one little-endian number: byte ``i`` of the payload is bits ``8*i..8*i+7``.
The cores shift payload bytes in and out of registers of these layouts, no per-field muxes.
"""
from amaranth.hdl import Cat, Signal, signed, unsigned
from amaranth.lib import data

from . import frames

__all__ = ["PReqMotor", "PResMotor", "Setpoints", "Feedback", "byte_mux", "rx_header"]

PReqMotor = data.StructLayout({"setpoint": signed(32), "mode": unsigned(8)})
PResMotor = data.StructLayout({"position": signed(32), "velocity": signed(16),
                               "displacement": signed(16), "current": signed(16),
                               "status": unsigned(16)})
Setpoints = data.ArrayLayout(PReqMotor, frames.MOTORS)
Feedback = data.ArrayLayout(PResMotor, frames.MOTORS)

assert PReqMotor.size == 8 * frames.PREQ_MOTOR_BYTES
assert PResMotor.size == 8 * frames.PRES_MOTOR_BYTES


def byte_mux(m, index, table, default):
    """A comb byte selected by ``index`` from ``table`` {position: int or Value}."""
    out = Signal(8)
    with m.Switch(index):
        for k, v in table.items():
            with m.Case(k):
                m.d.comb += out.eq(v)
        with m.Default():
            m.d.comb += out.eq(default)
    return out



def rx_header(m, rx, fields, payload):
    """Parse the frame on ``rx`` (:class:`~.rmii.RMIIRx` bytes) while it arrives.

    ``fields`` {name: (first byte index, bytes)}: latched little-endian into Signals of that
    many bytes; ``payload``: bytes after the header shifted into a register, so its first byte
    ends up in bits 7..0 (the :mod:`.pdo` layouts).  Returns ``(eth_ok, fields, stage)``;
    ``eth_ok`` is set at ``sof`` and cleared by an EtherType that is not POWERLINK's."""
    eth_ok = Signal()
    sigs = {name: Signal(8 * n, name=f"rx_{name}") for name, (_, n) in fields.items()}
    cases = {12: ("eth", frames.ETHERTYPE >> 8), 13: ("eth", frames.ETHERTYPE & 0xFF)}
    for name, (at, n) in fields.items():
        for k in range(n):
            cases[at + k] = (name, k)
    stage = Signal(8 * payload)
    with m.If(rx.sof):
        m.d.sync += eth_ok.eq(1)
    with m.If(rx.stb):
        with m.Switch(rx.index):
            for index, (name, arg) in sorted(cases.items()):
                with m.Case(index):
                    if name == "eth":
                        with m.If(rx.data != arg):
                            m.d.sync += eth_ok.eq(0)
                    else:
                        m.d.sync += sigs[name][8 * arg:8 * arg + 8].eq(rx.data)
        with m.If((rx.index >= frames.HDR) & (rx.index < frames.HDR + payload)):
            m.d.sync += stage.eq(Cat(stage[8:], rx.data))
    return eth_ok, sigs, stage
