"""Per-sensor sweep capture, shared scanner and per-slot hit dump.

Per sensor (cheap, no arithmetic): the free-running fine time ``ft`` is loaded into ``r`` on
a rising and ``f`` on a falling edge; the pulse is then *pending* until the merged light
(``or_line``) ends.  If the merged pulse was sweep-class the pulse becomes *ready*, otherwise
it was part of a sync (partial or whole) and is dropped.

One shared scanner visits the sensors round-robin (one per cycle) and turns a ready pulse into
an angle to its centre, ``((r + f) / 2 - ref_ft)`` rounded to the nearest cycle, measured from
the rising edge of the sweeping station's sync.  The result is accumulated per sensor for the
current sweep slot.  At the next non-skip sync (``slot_end``) the dump writes one hit per sensor
that saw light in the slot, into the FIFO and the latest-value registers:

* ``valid`` only if the sensor saw exactly one pulse in the slot (a second one is a reflection
  or a glitch, and we cannot tell which is the direct one), the angle lies in the thesis window
  ``low < angle < high``, the slot's station is known (locked) and the slot is not longer than
  the fine-time range (missing syncs).
* ``timestamp`` is the 64-bit timestamp of the pulse centre (sync rise + angle).

At most one hit per sensor and slot reaches the FIFO, written at one per cycle right after the
sync: a FIFO of depth >= 2 N never overflows as long as the CPU drains N words per slot
(8.33 ms at 60 Hz rotors, i.e. 7 680 words/s for 64 sensors).
"""
from amaranth import *
from amaranth.lib import wiring, data
from amaranth.lib.wiring import In, Out

from .timing import LighthouseTiming

__all__ = ["HitCollector", "HitWord"]

HitWord = data.StructLayout({"angle": 19, "sensor": 10, "valid": 1, "axis": 1, "station": 1})
"""The thesis' 32-bit result field (bit 0 up): angle ticks, sensor id, valid, axis, station."""


class HitCollector(wiring.Component):
    """``sensors`` (1..1024) filtered lines in; hits out as ``hit_word``/``hit_ts`` with
    ``hit_stb`` (one per cycle at most, no back-pressure: the FIFO counts overflows)."""

    def __init__(self, sensors, timing=None):
        self.n = sensors
        self.t = timing or LighthouseTiming()
        ft = self.t.ft_bits
        super().__init__({
            "filt": In(sensors), "timestamp": In(64),
            "or_line": Out(1), "ft": Out(ft),
            # from the sync detector
            "too_long": In(1), "done": In(1), "sweep": In(1), "slot_end": In(1),
            "new_station": In(1), "new_axis": In(1), "new_ok": In(1),
            "new_ts": In(64), "new_ft": In(ft), "new_age": In(ft),
            # hits
            "hit_stb": Out(1), "hit_word": Out(HitWord), "hit_ts": Out(64),
            "dump_done": Out(1),
            "slot_station": Out(1), "slot_axis": Out(1),
            "ev_multi": Out(1), "ev_window": Out(1), "ev_unlocked": Out(1),
        })

    def elaborate(self, platform):
        m = Module()
        n, t = self.n, self.t
        ft_bits = t.ft_bits
        lo, hi = t.window
        ft = self.ft
        m.d.sync += ft.eq(ft + 1)

        prev = Signal(n)
        excl = Signal(n)     # lit while the merged light got too long: ignored until dark
        pend = Signal(n)
        ready = Signal(n)
        over = Signal(n)     # a second pulse before the first was scanned
        m.d.sync += prev.eq(self.filt)
        rise = self.filt & ~prev
        fall = ~self.filt & prev
        m.d.comb += self.or_line.eq((self.filt & ~excl).any())

        r = [Signal(ft_bits, name=f"r{i}") for i in range(n)]
        f = [Signal(ft_bits, name=f"f{i}") for i in range(n)]
        for i in range(n):
            # plain load-enable flops: no per-sensor arithmetic
            with m.If(rise[i]):
                m.d.sync += r[i].eq(ft)
            with m.If(fall[i]):
                m.d.sync += f[i].eq(ft)

        # excluded sensors rejoin when they go dark
        m.d.sync += excl.eq((excl & self.filt) | Mux(self.too_long, self.filt, 0))

        # pending -> ready (sweep-class light) or dropped (sync / too long)
        new_pend = fall & ~excl
        scan_clr = Signal(n)
        with m.If(self.done):
            with m.If(self.sweep):
                m.d.sync += [ready.eq((ready | pend) & ~scan_clr),
                             over.eq((over | (ready & pend)) & ~scan_clr)]
            with m.Else():
                m.d.sync += ready.eq(ready & ~scan_clr)
            m.d.sync += pend.eq(new_pend)
        with m.Else():
            m.d.sync += [pend.eq(pend | new_pend), ready.eq(ready & ~scan_clr),
                         over.eq(over & ~scan_clr)]

        # --- slot reference ---------------------------------------------------------------
        ref_ft = Signal(ft_bits)
        ref_ts = Signal(64)
        ref_ok = Signal()
        ref_station = Signal()
        ref_axis = Signal()
        age = Signal(ft_bits)
        age_max = (1 << ft_bits) - 1
        with m.If(age != age_max):
            m.d.sync += age.eq(age + 1)
        m.d.comb += [self.slot_station.eq(ref_station), self.slot_axis.eq(ref_axis)]

        # --- per-sensor slot accumulator ---------------------------------------------------
        acc_n = [Signal(2, name=f"acc_n{i}") for i in range(n)]      # 0, 1, 2 = several
        acc_a = [Signal(19, name=f"acc_a{i}") for i in range(n)]
        acc_win = Signal(n)
        acc_ref = Signal(n)

        # --- scanner: stage 1 selects, stage 2 computes and accumulates ----------------------
        dumping = Signal()
        idx = Signal(range(n))
        s_valid = Signal()
        s_idx = Signal(range(n))
        s_r = Signal(ft_bits)
        s_f = Signal(ft_bits)
        s_over = Signal()
        ra, fa = Array(r), Array(f)
        with m.If(~dumping):
            m.d.sync += idx.eq(Mux(idx == n - 1, 0, idx + 1))
        m.d.sync += [s_valid.eq(~dumping & ready.bit_select(idx, 1)), s_idx.eq(idx),
                     s_r.eq(ra[idx]), s_f.eq(fa[idx]), s_over.eq(over.bit_select(idx, 1))]
        with m.If(~dumping):
            m.d.comb += scan_clr.eq(ready & Cat(idx == i for i in range(n)))

        width = Signal(ft_bits)
        m.d.comb += width.eq(s_f - s_r)
        twice = Signal(ft_bits + 1)                      # 2 * (centre - ref), mod 2^(ft+1)
        m.d.comb += twice.eq(Cat(C(0, 1), s_r) + width - Cat(C(0, 1), ref_ft) + 1)
        angle = Signal(ft_bits)
        m.d.comb += angle.eq(twice[1:])                  # rounded to the nearest cycle
        win_ok = (angle > lo) & (angle < hi) & (age != age_max)
        a_sel = Array(acc_n)
        for i in range(n):
            with m.If(s_valid & (s_idx == i) & (width < t.sync_edges[0])):
                with m.If((acc_n[i] == 0) & ~s_over):
                    m.d.sync += [acc_n[i].eq(1), acc_a[i].eq(angle[:19]),
                                 acc_win[i].eq(win_ok), acc_ref[i].eq(ref_ok)]
                with m.Else():
                    m.d.sync += acc_n[i].eq(2)

        # --- dump at slot end ------------------------------------------------------------------
        d_idx = Signal(range(n))
        d_station = Signal()
        d_axis = Signal()
        d_ts = Signal(64)
        d_stage = Signal()         # a registered read of acc[d_idx] is in flight
        d_n = Signal(2)
        d_a = Signal(19)
        d_win = Signal()
        d_ref = Signal()
        d_sensor = Signal(range(n))
        wait = Signal()
        m.d.sync += [self.hit_stb.eq(0), self.dump_done.eq(0), self.ev_multi.eq(0), d_stage.eq(0),
                     self.ev_window.eq(0), self.ev_unlocked.eq(0)]
        with m.If(self.slot_end):
            m.d.sync += [d_station.eq(ref_station), d_axis.eq(ref_axis), d_ts.eq(ref_ts),
                         ref_station.eq(self.new_station), ref_axis.eq(self.new_axis),
                         ref_ok.eq(self.new_ok), ref_ts.eq(self.new_ts),
                         ref_ft.eq(self.new_ft), age.eq(self.new_age),
                         dumping.eq(1), wait.eq(1), d_idx.eq(0)]
        with m.Elif(dumping & wait):
            m.d.sync += wait.eq(0)               # lets the scanner's stage 2 finish
        with m.Elif(dumping):
            m.d.sync += [d_n.eq(Array(acc_n)[d_idx]), d_a.eq(Array(acc_a)[d_idx]),
                         d_win.eq(acc_win.bit_select(d_idx, 1)),
                         d_ref.eq(acc_ref.bit_select(d_idx, 1)),
                         d_sensor.eq(d_idx), d_stage.eq(1)]
            for i in range(n):
                with m.If(d_idx == i):
                    m.d.sync += acc_n[i].eq(0)
            with m.If(d_idx == n - 1):
                m.d.sync += dumping.eq(0)
            with m.Else():
                m.d.sync += d_idx.eq(d_idx + 1)

        with m.If(d_stage & (d_n != 0)):
            single = d_n == 1
            m.d.sync += [self.hit_stb.eq(1),
                         self.hit_word.angle.eq(d_a), self.hit_word.sensor.eq(d_sensor),
                         self.hit_word.valid.eq(single & d_win & d_ref),
                         self.hit_word.axis.eq(d_axis), self.hit_word.station.eq(d_station),
                         self.hit_ts.eq(d_ts + d_a),
                         self.ev_multi.eq(~single),
                         self.ev_window.eq(single & ~d_win),
                         self.ev_unlocked.eq(single & d_win & ~d_ref)]
        with m.If(d_stage & (d_sensor == n - 1)):
            m.d.sync += self.dump_done.eq(1)
        return m
