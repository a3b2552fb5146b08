"""Virtual MyoRobotics motor board: SPI slave (mode 1) + integer plant, and its Python twin.

Plant (all integers, ``>>`` rounds towards minus infinity in Python and in the gateware), one
update every ``step_cycles`` clock cycles, positions in encoder ticks * 2^16, velocities in
ticks per update * 2^16::

    stretch = xm - xl                                  # series-elastic spring (motor - load)
    fs  = max(0, stretch) * k_spring >> 16             # a tendon pulls, never pushes
    am  = (pwm * k_pwm - (vm * k_damp >> 16) - fs) >> j_shift      # BLDC + gearbox
    vm += am ; xm += vm
    al  = (fs - (vl * l_damp >> 16) - f_load) >> l_shift           # load (mass, gravity f_load)
    vl += al ; xl += vl ; if xl < 0: xl = vl = 0                   # load rests on the floor

Board outputs: position = xm >> 16 (s32), velocity = sat16(vm * vel_gain >> 16),
current = sat16(pwm * k_pwm - (vm * k_damp >> 16) >> cur_shift), displacement =
sat15(stretch >> (16 + disp_shift)), sensor1 = load position (xl >> 16, low 16 bits),
sensor2 = ``board_id``.

Board side of the frame (it answers one word late, see :mod:`.frame`): MISO word ``i`` is
field ``i`` of ``[error_flags, message type 0x8000, pwm echo, ctrl1 echo, ctrl2 echo, pos_hi,
pos_lo, velocity, current, displacement & 0x7FFF, sensor1, sensor2]``; word 0 of a frame
(0x8000 on MOSI) snapshots the outputs, word 1 sets the PWM (15-bit signed).  With
``echo=False`` MISO words 0..4 are 0 (a board that only answers from word 5 on, as the
thesis describes the real ones).  While ``plugged`` is 0 the board ignores the bus and does
not drive MISO (the bus pull-up then reads 0xFFFF) and its motor coasts with PWM 0.

Faults for the tests: while ``unplug`` is 1 the board unplugs itself at SCK rising edge
``unplug_at`` (0..191: 16 * word + bit) of its next frame, until ``unplug`` returns to 0
(an unconnected ``unplug`` input, 0, never unplugs);
``MyoBoardBus(miso_delay=d)`` delays MISO by ``d`` clock cycles (cable + level shifters).
"""
from dataclasses import dataclass, asdict, replace

from amaranth.hdl import Module, Signal, Mux, Cat, Const, signed
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

__all__ = ["PlantParams", "PlantModel", "Plant", "MyoBoard", "MyoBoardBus",
           "THESIS_PLANT", "FAST_PLANT", "FAST_TENDON"]


@dataclass(frozen=True)
class PlantParams:
    """Integer plant constants (see the module docstring for the equations)."""
    step_cycles: int = 2500       # clock cycles per plant update (50 us at 50 MHz)
    k_pwm: int = 105              # drive per PWM unit
    k_damp: int = 56000           # viscous friction of motor + gearbox (2^-16)
    j_shift: int = 7              # motor inertia = 2^j_shift
    k_spring: int = 0             # spring stiffness (2^-16); 0 = no tendon attached
    l_damp: int = 0
    l_shift: int = 8
    f_load: int = 0               # constant load force (gravity), same units as the drive
    vel_gain: int = 20            # velocity word = ticks per update * vel_gain (20: ticks/ms)
    cur_shift: int = 8
    disp_shift: int = 0           # motor ticks per displacement tick = 2^disp_shift

    def __post_init__(self):
        for k, v in asdict(self).items():
            if not isinstance(v, int) or v < 0:
                raise ValueError(f"PlantParams.{k} must be a non-negative integer, not {v!r}")
        if self.step_cycles < 1:
            raise ValueError(f"PlantParams.step_cycles must be >= 1, not {self.step_cycles!r}")
        for k in ("j_shift", "l_shift", "cur_shift", "disp_shift"):
            if getattr(self, k) > 24:
                raise ValueError(f"PlantParams.{k} must be <= 24, not {getattr(self, k)!r}")


#: Motor with only its gearbox as load (thesis section 4.1), 50 us updates at 50 MHz: free
#: speed 150 ticks/ms at PWM 4000, mechanical time constant 7.5 ms, no tendon.
THESIS_PLANT = PlantParams()
#: A light, fast motor (no tendon) so closed loops settle within ~50 short frames in pysim.
FAST_PLANT = PlantParams(step_cycles=200, k_pwm=3000, k_damp=65536, j_shift=4, vel_gain=4)
#: FAST_PLANT with a tendon spring to a load heavier than the test forces (it stays on the
#: floor): the displacement then follows the motor against the spring.
FAST_TENDON = replace(FAST_PLANT, k_spring=3000, l_damp=65536, l_shift=6, f_load=6_000_000)


def _sat(v, bits):
    lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    return max(lo, min(hi, v))


class PlantModel:
    """Python reference of :class:`Plant`, bit-exact."""

    def __init__(self, params=THESIS_PLANT):
        self.p = params
        self.xm = self.vm = self.xl = self.vl = 0
        self.pwm = 0

    def _drive(self):
        return self.pwm * self.p.k_pwm - ((self.vm * self.p.k_damp) >> 16)

    def step(self):
        p = self.p
        stretch = self.xm - self.xl
        fs = (max(0, stretch) * p.k_spring) >> 16
        am = (self._drive() - fs) >> p.j_shift
        self.vm += am
        self.xm += self.vm
        al = (fs - ((self.vl * p.l_damp) >> 16) - p.f_load) >> p.l_shift
        self.vl += al
        self.xl += self.vl
        if self.xl < 0:
            self.xl = self.vl = 0

    @property
    def position(self):
        v = (self.xm >> 16) & 0xFFFFFFFF
        return v - (1 << 32) if v & 0x80000000 else v

    @property
    def velocity(self):
        return _sat((self.vm * self.p.vel_gain) >> 16, 16)

    @property
    def current(self):
        return _sat(self._drive() >> self.p.cur_shift, 16)

    @property
    def displacement(self):
        return _sat((self.xm - self.xl) >> (16 + self.p.disp_shift), 15)

    @property
    def load_position(self):
        return (self.xl >> 16) & 0xFFFF


def _sat_hw(v, bits):
    lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    return Mux(v < lo, lo, Mux(v > hi, hi, v))


class Plant(wiring.Component):
    """Gateware of the plant: ``pwm`` (s16) held, one update per ``step_cycles`` cycles.

    ``xm``/``vm``/``xl``/``vl`` are the raw states (for tests); the rest are the board outputs.
    """

    def __init__(self, params=THESIS_PLANT):
        if not isinstance(params, PlantParams):
            raise TypeError(f"params must be a PlantParams, not {params!r}")
        self.p = params
        super().__init__({
            "pwm": In(signed(16)),
            "stepped": Out(1),
            "xm": Out(signed(64)), "vm": Out(signed(48)),
            "xl": Out(signed(64)), "vl": Out(signed(48)),
            "position": Out(signed(32)), "velocity": Out(signed(16)), "current": Out(signed(16)),
            "displacement": Out(signed(16)), "load_position": Out(16),
        })

    def elaborate(self, platform):
        # Why the products are registered: the plant steps once per ``step_cycles`` clocks, but
        # combinational products are evaluated by Verilator on every clock (>64-bit ones with
        # its slow wide-word helpers), 60 boards in the POWERLINK model.  Each product of a
        # state is therefore kept in a register computed from the state's next value in the
        # step's cycle, so that between steps only the pwm * k_pwm term changes; every
        # output still equals the same function of the current state (bit-exact with
        # :class:`PlantModel`, checked by the tests).
        m = Module()
        p = self.p
        timer = Signal(range(p.step_cycles))
        xm, vm, xl, vl = self.xm, self.vm, self.xl, self.vl

        def prod(v, k):
            # v * k >> 16 for a PlantParams constant k; k = 0 (no tendon, no load damping in
            # THESIS_PLANT) folded away instead of a multiplier by zero
            if k == 0:
                return Const(0, signed(2))
            return (v * k) >> 16

        damp = Signal(signed(64))       # vm * k_damp >> 16 of the current vm
        fs = Signal(signed(64))         # spring force of the current stretch
        ldamp = Signal(signed(64))      # vl * l_damp >> 16 of the current vl
        vel = Signal(signed(16))        # the velocity word of the current vm

        drive = Signal(signed(64))
        m.d.comb += drive.eq(self.pwm * p.k_pwm - damp)
        stretch = Signal(signed(64))
        m.d.comb += stretch.eq(xm - xl)
        vm_n = Signal(signed(48))
        m.d.comb += vm_n.eq(vm + ((drive - fs) >> p.j_shift))
        xm_n = Signal(signed(64))
        m.d.comb += xm_n.eq(xm + vm_n)
        vl_a = Signal(signed(48))
        m.d.comb += vl_a.eq(vl + ((fs - ldamp - p.f_load) >> p.l_shift))
        xl_a = Signal(signed(64))
        m.d.comb += xl_a.eq(xl + vl_a)
        rest = xl_a < 0
        xl_n = Mux(rest, 0, xl_a)
        vl_n = Mux(rest, 0, vl_a)
        st_n = Signal(signed(64))
        m.d.comb += st_n.eq(xm_n - xl_n)

        m.d.comb += self.stepped.eq(timer == p.step_cycles - 1)
        with m.If(self.stepped):
            m.d.sync += [timer.eq(0), vm.eq(vm_n), xm.eq(xm_n), xl.eq(xl_n), vl.eq(vl_n),
                         damp.eq(prod(vm_n, p.k_damp)),
                         fs.eq(prod(Mux(st_n < 0, 0, st_n), p.k_spring)),
                         ldamp.eq(prod(vl_n, p.l_damp)),
                         vel.eq(_sat_hw(prod(vm_n, p.vel_gain), 16))]
        with m.Else():
            m.d.sync += timer.eq(timer + 1)

        m.d.comb += [
            self.position.eq(xm >> 16),
            self.velocity.eq(vel),
            self.current.eq(_sat_hw(drive >> p.cur_shift, 16)),
            self.displacement.eq(_sat_hw(stretch >> (16 + p.disp_shift), 15)),
            self.load_position.eq(xl >> 16),
        ]
        return m


class MyoBoard(wiring.Component):
    """One virtual motor board on a shared bus (slave view of the pins).

    Ports: ``sck``, ``mosi``, ``ss_n`` (its own select) in; ``miso`` + ``miso_oe`` out (the
    board drives MISO only while selected and plugged); ``plugged`` in (init 1);
    ``unplug`` + ``unplug_at`` in (see the module docstring);
    ``echo`` (parameter): MISO words 0..4 as listed above, or all 0; ``pwm`` out (the PWM it applies, s16); ``plant`` state outputs via ``position`` etc.

    It answers in the cycle it sees a rising SCK edge (like a real slave within
    nanoseconds); :class:`MyoBoardBus` can delay the answer (``miso_delay``).
    """

    def __init__(self, params=THESIS_PLANT, board_id=0, echo=True):
        if not isinstance(board_id, int) or not 0 <= board_id <= 0xFFFF:
            raise ValueError(f"board_id must be an integer in 0..65535, not {board_id!r}")
        self.params = params
        self.board_id = board_id
        self.echo = bool(echo)
        super().__init__({
            "sck": In(1), "mosi": In(1), "ss_n": In(1, init=1),
            "miso": Out(1), "miso_oe": Out(1),
            "plugged": In(1, init=1),
            "unplug": In(1),
            "unplug_at": In(8),
            "pwm": Out(signed(16)),
            "position": Out(signed(32)), "velocity": Out(signed(16)),
            "displacement": Out(signed(16)),
            "frames": Out(32),
        })

    def elaborate(self, platform):
        m = Module()
        m.submodules.plant = plant = Plant(self.params)
        gone = Signal()        # unplugged by unplug_at
        plugged = Signal()
        m.d.comb += plugged.eq(self.plugged & ~gone)
        m.d.comb += [plant.pwm.eq(Mux(plugged, self.pwm, 0)),
                     self.position.eq(plant.position), self.velocity.eq(plant.velocity),
                     self.displacement.eq(plant.displacement)]

        sck_d = Signal()
        ss_d = Signal(init=1)
        m.d.sync += [sck_d.eq(self.sck), ss_d.eq(self.ss_n)]
        sel = ~self.ss_n & plugged
        rise = sel & self.sck & ~sck_d
        fall = sel & ~self.sck & sck_d
        ss_fall = sel & ss_d
        ss_rise = self.ss_n & ~ss_d & plugged

        widx = Signal(range(13), init=12)   # 12: not in a frame, answer error flags
        txsh = Signal(16)
        rxsh = Signal(16)
        nbits = Signal(range(17))
        miso_q = Signal()
        snap = [Signal(16, name=f"snap{i}") for i in range(12)]   # snap[i]: MISO word i
        ctrl = [Signal(16, name=f"ctrl{i}") for i in range(2)]
        if self.echo:
            m.d.comb += [snap[0].eq(0), snap[1].eq(0x8000), snap[2].eq(self.pwm & 0x7FFF),
                         snap[3].eq(ctrl[0]), snap[4].eq(ctrl[1])]
        else:
            m.d.comb += [snap[i].eq(0) for i in range(5)]
        bitpos = Signal(8)
        m.d.comb += bitpos.eq(Mux(widx == 12, 0, widx) * 16 + nbits)
        with m.If(~self.unplug):
            m.d.sync += gone.eq(0)
        with m.Elif(rise & (bitpos == self.unplug_at)):
            m.d.sync += gone.eq(1)

        m.d.comb += [self.miso_oe.eq(sel), self.miso.eq(Mux(rise, txsh[15], miso_q))]
        with m.If(ss_fall):
            word = Signal(16)
            with m.Switch(widx):
                for i in range(12):
                    with m.Case(i):
                        m.d.comb += word.eq(snap[i])
                with m.Default():
                    m.d.comb += word.eq(0)
            m.d.sync += [txsh.eq(word), nbits.eq(0)]
        with m.If(rise):
            m.d.sync += [miso_q.eq(txsh[15]), txsh.eq(txsh << 1)]
        with m.If(fall):
            m.d.sync += [rxsh.eq(Cat(self.mosi, rxsh[:15])), nbits.eq(nbits + 1)]
        with m.If(ss_rise & (nbits == 16)):
            with m.If(rxsh == 0x8000):
                m.d.sync += [widx.eq(1), self.frames.eq(self.frames + 1),
                             snap[5].eq(plant.position[16:]), snap[6].eq(plant.position[:16]),
                             snap[7].eq(plant.velocity), snap[8].eq(plant.current),
                             snap[9].eq(plant.displacement[:15]), snap[10].eq(plant.load_position),
                             snap[11].eq(self.board_id)]
            with m.Elif(widx < 12):
                m.d.sync += widx.eq(widx + 1)
            with m.If(widx == 1):
                m.d.sync += self.pwm.eq(rxsh[:15].as_signed())
            with m.If(widx == 2):
                m.d.sync += ctrl[0].eq(rxsh)
            with m.If(widx == 3):
                m.d.sync += ctrl[1].eq(rxsh)
        with m.If(~plugged):
            # unplugged: the motor loses its command; a re-plugged board starts unsynchronised
            m.d.sync += [self.pwm.eq(0), widx.eq(12)]
        return m


class MyoBoardBus(wiring.Component):
    """``n_boards`` virtual boards on one shared bus, MISO with a pull-up (reads 1 when no
    board drives it).  Connect ``bus`` to a master's SPI bus (``ss_n`` bit i = board i).

    Ports: ``bus`` (flipped :class:`~.spi_phy.SPIBusSignature`), ``plugged`` (n bits, init all
    ones), ``unplug<i>``/``unplug_at<i>`` (see :class:`MyoBoard`), ``position<i>``/``pwm<i>`` for
    observation.  ``miso_delay`` (clock cycles, 0..255) delays the MISO line; ``echo`` as
    in :class:`MyoBoard`.
    """

    def __init__(self, n_boards=1, params=THESIS_PLANT, first_id=0, miso_delay=0, echo=True):
        from .spi_phy import SPIBusSignature
        if not isinstance(n_boards, int) or not 1 <= n_boards <= 64:
            raise ValueError(f"MyoBoardBus n_boards must be an integer in 1..64, not {n_boards!r}")
        if not isinstance(miso_delay, int) or not 0 <= miso_delay <= 255:
            raise ValueError(f"MyoBoardBus miso_delay must be an integer number of clock cycles "
                             f"in 0..255, not {miso_delay!r}")
        self.n_boards = n_boards
        self.params = params
        self.first_id = first_id
        self.miso_delay = miso_delay
        self.echo = echo
        members = {"bus": In(SPIBusSignature(n_boards)),
                   "plugged": In(n_boards, init=(1 << n_boards) - 1)}
        for i in range(n_boards):
            members[f"unplug{i}"] = In(1)
            members[f"unplug_at{i}"] = In(8)
            members[f"position{i}"] = Out(signed(32))
            members[f"pwm{i}"] = Out(signed(16))
        super().__init__(members)

    def elaborate(self, platform):
        m = Module()
        drive = []
        for i in range(self.n_boards):
            b = MyoBoard(self.params, self.first_id + i, self.echo)
            m.submodules[f"board{i}"] = b
            m.d.comb += [b.sck.eq(self.bus.sck), b.mosi.eq(self.bus.mosi),
                         b.ss_n.eq(self.bus.ss_n[i]), b.plugged.eq(self.plugged[i]),
                         b.unplug.eq(getattr(self, f"unplug{i}")),
                         b.unplug_at.eq(getattr(self, f"unplug_at{i}")),
                         getattr(self, f"position{i}").eq(b.position),
                         getattr(self, f"pwm{i}").eq(b.pwm)]
            drive.append((b.miso_oe, b.miso))
        any_oe = Const(0)
        value = Const(0)
        for oe, v in drive:
            any_oe = any_oe | oe
            value = value | (oe & v)
        line = value | ~any_oe
        for k in range(self.miso_delay):
            q = Signal(init=1, name=f"miso_dly{k}")
            m.d.sync += q.eq(line)
            line = q
        m.d.comb += self.bus.miso.eq(line)
        return m
