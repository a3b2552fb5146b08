"""Time-multiplexed integer PID shared by the motors of one bus.

One :class:`PIDUnit` serves ``n_motors`` motors with a single 16x32 multiplier (4 products
per run, one per cycle), so one bus costs one multiplier however many boards it has.  A run
takes :data:`RUN_CYCLES` clock cycles; runs are requested one at a time after each frame
(a frame is at least 12 x 97 cycles, so a request never finds the unit busy).

The arithmetic is specified (bit-exactly) by :func:`.reference.pid_step`; the intermediate
widths here are wide enough that nothing wraps: products 48 bit, sums 52 bit.
"""
from amaranth.hdl import Module, Signal, Mux, Array, signed, unsigned
from amaranth.lib import data, wiring
from amaranth.lib.wiring import In, Out

from .reference import PWM, PWM_MAX, PWM_MIN

__all__ = ["PIDParamLayout", "PIDUnit", "RUN_CYCLES"]

RUN_CYCLES = 13  # start pulse to done pulse, see the FSM below (checked by the tests)

PIDParamLayout = data.StructLayout({
    "mode": unsigned(2),
    "sp": signed(32),
    "kp": signed(16), "ki": signed(16), "kd": signed(16), "kff": signed(16),
    "deadband": unsigned(16),
    "out_max": signed(16), "out_min": signed(16),
    "int_max": signed(16), "int_min": signed(16),
})


def _sat(m, dst, v, lo, hi):
    """dst = max(lo, min(hi, v)) as in the reference (lo wins when lo > hi)."""
    m.d.sync += dst.eq(Mux(v < lo, lo, Mux(v > hi, Mux(hi < lo, lo, hi), v)))


class PIDUnit(wiring.Component):
    """PID runs for ``n_motors`` motors, state (integral, last error) kept per motor.

    Ports:
      * ``start`` + ``motor``: request a run of that motor (ignored while ``busy``).
      * ``sel``: the motor being loaded; the owner must present that motor's ``par``
        (:data:`PIDParamLayout`), ``pos`` (s32), ``vel`` (s16), ``disp`` (s16) and ``clear``
        combinationally.  ``clear = 1`` clears the motor's state and outputs 0.
      * ``done``: one-cycle pulse with ``out_motor``, ``out`` (s16 PWM), ``saturated``.
    """

    def __init__(self, n_motors=1, frac_bits=8):
        if not isinstance(n_motors, int) or not 1 <= n_motors <= 64:
            raise ValueError(f"PIDUnit n_motors must be an integer in 1..64, not {n_motors!r}")
        if not isinstance(frac_bits, int) or not 0 <= frac_bits <= 16:
            raise ValueError(f"PIDUnit frac_bits must be an integer in 0..16, not {frac_bits!r}")
        self.n_motors = n_motors
        self.frac_bits = frac_bits
        super().__init__({
            "start": In(1), "motor": In(range(n_motors)),
            "sel": Out(range(n_motors)),
            "par": In(PIDParamLayout),
            "pos": In(signed(32)), "vel": In(signed(16)), "disp": In(signed(16)),
            "clear": In(1),
            "busy": Out(1),
            "done": Out(1), "out_motor": Out(range(n_motors)),
            "out": Out(signed(16)), "saturated": Out(1),
        })

    def elaborate(self, platform):
        m = Module()
        n, F = self.n_motors, self.frac_bits
        S32_MIN, S32_MAX = -(1 << 31), (1 << 31) - 1

        # per-motor state
        integs = Array(Signal(signed(40), name=f"integ{i}") for i in range(n))
        lasts = Array(Signal(signed(32), name=f"last_err{i}") for i in range(n))
        primeds = Array(Signal(name=f"primed{i}") for i in range(n))
        modes = Array(Signal(2, name=f"mode{i}") for i in range(n))

        k = Signal(range(n))
        p = Signal(PIDParamLayout)
        pv = Signal(signed(32))
        integ = Signal(signed(40))
        last = Signal(signed(32))
        primed = Signal()
        err = Signal(signed(32))
        derr = Signal(signed(32))
        in_db = Signal()
        hi = Signal(signed(16))
        lo = Signal(signed(16))
        pt = Signal(signed(48))
        dt = Signal(signed(48))
        inc = Signal(signed(48))
        ff = Signal(signed(48))
        s_pdf = Signal(signed(52))
        cand = Signal(signed(52))
        u = Signal(signed(52))
        m.d.comb += self.saturated.eq(self.out != u)   # u: the value before the output clamp

        # the one multiplier, registered: operands chosen by the state
        mul_a = Signal(signed(16))
        mul_b = Signal(signed(32))
        prod = Signal(signed(48))
        m.d.sync += prod.eq(mul_a * mul_b)

        m.d.comb += [self.sel.eq(k), self.out_motor.eq(k)]

        def writeback(i_val, last_val, primed_val):
            m.d.sync += [integs[k].eq(i_val), lasts[k].eq(last_val), primeds[k].eq(primed_val),
                         modes[k].eq(p.mode)]

        with m.FSM():
            with m.State("IDLE"):
                with m.If(self.start):
                    m.d.sync += k.eq(self.motor)
                    m.next = "LOAD"
            with m.State("LOAD"):
                m.d.comb += self.busy.eq(1)
                m.d.sync += [
                    p.eq(self.par),
                    pv.eq(Mux(self.par.mode == 0, self.pos,
                              Mux(self.par.mode == 1, self.vel, self.disp))),
                    hi.eq(Mux(self.par.out_max > PWM_MAX, PWM_MAX, self.par.out_max)),
                    lo.eq(Mux(self.par.out_min < PWM_MIN, PWM_MIN, self.par.out_min)),
                ]
                fresh = self.clear | (modes[k] != self.par.mode)
                m.d.sync += [integ.eq(Mux(fresh, 0, integs[k])), last.eq(lasts[k]),
                             primed.eq(~fresh & primeds[k])]
                with m.If(self.clear):
                    m.d.sync += [p.mode.eq(self.par.mode), self.out.eq(0), u.eq(0)]
                    m.next = "CLEAR"
                with m.Else():
                    m.next = "ERR"
            with m.State("CLEAR"):
                m.d.comb += self.busy.eq(1)
                writeback(0, 0, 0)
                m.next = "DONE"
            with m.State("ERR"):
                m.d.comb += self.busy.eq(1)
                diff = p.sp - pv
                _sat(m, err, diff, S32_MIN, S32_MAX)
                with m.If(p.mode == PWM):
                    _sat(m, self.out, p.sp, lo, hi)
                    m.d.sync += u.eq(p.sp)
                    writeback(0, 0, 0)
                    m.next = "DONE"
                with m.Else():
                    m.next = "DERR"
            with m.State("DERR"):
                m.d.comb += [self.busy.eq(1), mul_a.eq(p.kp), mul_b.eq(err)]
                dd = err - last
                with m.If(primed):
                    _sat(m, derr, dd, S32_MIN, S32_MAX)
                with m.Else():
                    m.d.sync += derr.eq(0)
                m.d.sync += in_db.eq(Mux(err < 0, -err, err) < p.deadband)
                m.next = "MP"
            with m.State("MP"):
                m.d.comb += [self.busy.eq(1), mul_a.eq(p.kd), mul_b.eq(derr)]
                m.d.sync += pt.eq(Mux(in_db, 0, prod))
                m.next = "MD"
            with m.State("MD"):
                m.d.comb += [self.busy.eq(1), mul_a.eq(p.ki), mul_b.eq(err)]
                m.d.sync += dt.eq(Mux(in_db, 0, prod))
                m.next = "MI"
            with m.State("MI"):
                m.d.comb += [self.busy.eq(1), mul_a.eq(p.kff), mul_b.eq(p.sp)]
                m.d.sync += inc.eq(Mux(in_db, 0, prod))
                m.next = "MF"
            with m.State("MF"):
                m.d.comb += self.busy.eq(1)
                m.d.sync += [ff.eq(prod), s_pdf.eq(pt + dt)]
                m.next = "SUM"
            with m.State("SUM"):
                m.d.comb += self.busy.eq(1)
                m.d.sync += s_pdf.eq(s_pdf + ff)
                m.next = "WINDUP"
            with m.State("WINDUP"):
                # conditional integration: no integrating further into a saturated output
                m.d.comb += self.busy.eq(1)
                u0 = Signal(signed(52))
                m.d.comb += u0.eq((s_pdf + integ) >> F)
                hold = ((u0 > hi) & (inc > 0)) | ((u0 < lo) & (inc < 0))
                m.d.sync += cand.eq(Mux(hold, integ, integ + inc))
                m.next = "ICLAMP"
            with m.State("ICLAMP"):
                m.d.comb += self.busy.eq(1)
                ilo = Signal(signed(40))
                ihi = Signal(signed(40))
                m.d.comb += [ilo.eq(p.int_min << F), ihi.eq(p.int_max << F)]
                _sat(m, integ, cand, ilo, ihi)
                m.next = "OUT"
            with m.State("OUT"):
                m.d.comb += self.busy.eq(1)
                m.d.sync += u.eq((s_pdf + integ) >> F)
                m.next = "OCLAMP"
            with m.State("OCLAMP"):
                m.d.comb += self.busy.eq(1)
                _sat(m, self.out, u, lo, hi)
                writeback(integ, err, 1)
                m.next = "DONE"
            with m.State("DONE"):
                m.d.comb += self.done.eq(1)
                m.next = "IDLE"
        return m
