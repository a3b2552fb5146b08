"""Gateware layouts of the 12-motor process data, generated from :mod:`.frames`.

A :class:`~amaranth.lib.data.StructLayout` packs its fields LSB first in declaration order,
so ``Setpoints`` (480 bit) *is* the PReq payload and ``Feedback`` (1152 bit) *is* the PRes
payload read as one little-endian number: byte ``i`` of the payload is bits ``8*i..8*i+7``.
The cores shift payload bytes in and out of registers of these layouts, no per-field muxes.
"""
from amaranth.hdl import Signal, signed, unsigned
from amaranth.lib import data

from . import frames

__all__ = ["PReqMotor", "PResMotor", "Setpoints", "Feedback", "byte_mux"]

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

