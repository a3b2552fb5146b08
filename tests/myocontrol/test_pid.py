"""PIDUnit == reference.pid_step, bit for bit; anti-windup; deadband; state per motor."""
import random

from amaranth.sim import Simulator

from cores.myocontrol.pid import PIDUnit, RUN_CYCLES
from cores.myocontrol.reference import (PIDParams, PIDState, pid_step, POSITION, VELOCITY,
                                        DISPLACEMENT, PWM)

FIELDS = ("mode", "sp", "kp", "ki", "kd", "kff", "deadband", "out_max", "out_min", "int_max",
          "int_min")


def run_vectors(vectors, n_motors=3, frac_bits=8):
    """vectors: [(motor, PIDParams, pos, vel, disp, clear)] -> [(out, sat, cycles)]"""
    dut = PIDUnit(n_motors, frac_bits)
    results = []

    async def tb(ctx):
        for motor, p, pos, vel, disp, clear in vectors:
            ctx.set(dut.motor, motor)
            ctx.set(dut.start, 1)
            await ctx.tick()
            ctx.set(dut.start, 0)
            assert ctx.get(dut.sel) == motor
            ctx.set(dut.par, {f: getattr(p, f) for f in FIELDS})
            ctx.set(dut.pos, pos)
            ctx.set(dut.vel, vel)
            ctx.set(dut.disp, disp)
            ctx.set(dut.clear, clear)
            cycles = 1
            while not ctx.get(dut.done):
                await ctx.tick()
                cycles += 1
            results.append((ctx.get(dut.out), ctx.get(dut.saturated), cycles))
            await ctx.tick()

    sim = Simulator(dut)
    sim.add_clock(20e-9)
    sim.add_testbench(tb)
    sim.run()
    return results


def reference(vectors, n_motors=3, frac_bits=8):
    states = [PIDState() for _ in range(n_motors)]
    out = []
    for motor, p, pos, vel, disp, clear in vectors:
        if clear:
            states[motor] = PIDState(mode=p.mode)
            out.append((0, 0))
            continue
        o, s, states[motor] = pid_step(p, pos, vel, disp, states[motor], frac_bits)
        out.append((o, int(s)))
    return out


def rand_s(rng, bits):
    # mix full-range values with small ones so both overflow paths and normal control occur
    if rng.random() < 0.3:
        return rng.randrange(-(1 << (bits - 1)), 1 << (bits - 1))
    return rng.randrange(-300, 300)


def random_vectors(rng, count, n_motors=3):
    vec = []
    for _ in range(count):
        p = PIDParams(
            mode=rng.choice([POSITION, POSITION, VELOCITY, DISPLACEMENT, PWM]),
            sp=rand_s(rng, 32) * rng.choice([1, 100]) if rng.random() < 0.5 else rand_s(rng, 32),
            kp=rand_s(rng, 16), ki=rand_s(rng, 16), kd=rand_s(rng, 16), kff=rand_s(rng, 16),
            deadband=rng.choice([0, 0, rng.randrange(0, 50), rng.randrange(0, 1 << 16)]),
            out_max=rng.choice([4000, rand_s(rng, 16)]), out_min=rng.choice([-4000, rand_s(rng, 16)]),
            int_max=rng.choice([2000, rand_s(rng, 16)]), int_min=rng.choice([-2000, rand_s(rng, 16)]),
        )
        p = PIDParams(**{**p.__dict__, "sp": max(-(1 << 31), min((1 << 31) - 1, p.sp))})
        vec.append((rng.randrange(n_motors), p, rand_s(rng, 32), rand_s(rng, 16), rand_s(rng, 15),
                    int(rng.random() < 0.03)))
    return vec


def test_pid_matches_reference_random():
    rng = random.Random(1234)
    vec = random_vectors(rng, 2500)
    hw = run_vectors(vec)
    ref = reference(vec)
    for i, ((o, s, _), (ro, rs)) in enumerate(zip(hw, ref)):
        assert (o, s) == (ro, rs), f"vector {i}: {vec[i]} hw={o, s} ref={ro, rs}"
    # the random set must exercise the interesting paths, else this test proves little
    assert sum(s for _, s, _ in hw) > 200 and sum(1 for _, s, _ in hw if not s) > 200


def test_pid_run_cycles():
    vec = [(0, PIDParams(kp=256, sp=10), 0, 0, 0, 0)]
    (_, _, cycles), = run_vectors(vec)
    assert cycles == RUN_CYCLES


def test_pid_frac_bits_0_and_16():
    rng = random.Random(7)
    for fb in (0, 16):
        vec = random_vectors(rng, 300)
        hw = [(o, s) for o, s, _ in run_vectors(vec, frac_bits=fb)]
        assert hw == reference(vec, frac_bits=fb)


def test_antiwindup_integral_does_not_wind_up():
    """Output saturated for 200 runs: the integral must stop growing, and the output must leave
    saturation on the first run after the error changes sign (no unwinding delay)."""
    p = PIDParams(mode=POSITION, sp=1000, kp=256 * 2, ki=64, out_max=1000, out_min=-1000,
                  int_max=900, int_min=-900)
    vec = [(0, p, 0, 0, 0, 0)] * 200 + [(0, p, 1010, 0, 0, 0)]
    hw = run_vectors(vec, n_motors=1)
    assert all(o == 1000 and s for o, s, _ in hw[:200])
    # P alone (2 * 1000) saturates, so a working guard never integrates: after the sign change
    # P = 2 * -10 = -20, I = 64 * -10 / 256 = -2.5, out = floor(-22.5) = -23.
    assert hw[200][0] == -23
    # The original's always-true guard keeps integrating up to int_max = 900 and would still
    # push forward (+880) after the target is passed: this is what the test rules out.
    integ = 0
    for _ in range(200):
        integ = min(900 << 8, integ + 64 * 1000)
    assert (512 * -10 + integ + 64 * -10) >> 8 > 800
    assert [(o, s) for o, s, _ in hw] == reference(vec, n_motors=1)


def test_integral_clamps_at_int_max():
    """Unsaturated output: the integral grows by ki*err per run and stops at int_max."""
    p = PIDParams(mode=POSITION, sp=100, kp=0, ki=256, out_max=4000, out_min=-4000,
                  int_max=350, int_min=-350)
    vec = [(0, p, 0, 0, 0, 0)] * 6
    outs = [o for o, _, _ in run_vectors(vec, n_motors=1)]
    assert outs == [100, 200, 300, 350, 350, 350]


def test_deadband():
    p = PIDParams(mode=POSITION, sp=100, kp=256, ki=256, deadband=20)
    # |err| = 19 < 20: P off, integral frozen (0) -> 0; |err| = 20: P = 20, I = 20
    outs = [o for o, _, _ in run_vectors([(0, p, 81, 0, 0, 0), (0, p, 80, 0, 0, 0)], n_motors=1)]
    assert outs == [0, 40]


def test_state_is_per_motor_and_cleared():
    p = PIDParams(mode=POSITION, sp=10, ki=256)
    vec = [(0, p, 0, 0, 0, 0), (0, p, 0, 0, 0, 0), (1, p, 0, 0, 0, 0), (0, p, 0, 0, 0, 1),
           (0, p, 0, 0, 0, 0)]
    assert [o for o, _, _ in run_vectors(vec, n_motors=2)] == [10, 20, 10, 0, 10]
