"""Bit-exact Python model of :class:`~.pid.PIDUnit` (one PID run of one motor).

All quantities are Python integers.  The hardware computes the same expressions with wide
enough intermediate widths that nothing overflows, so the results agree bit for bit.

One run, with ``F = frac_bits``::

    pv    = position | velocity | displacement          (by mode)
    err   = sat32(sp - pv)
    derr  = sat32(err - last_err)   (0 on the first run after a reset)
    inside deadband (|err| < deadband): P = D = 0, integral frozen
    P = kp*err, D = kd*derr, FF = kff*sp, inc = ki*err       (units 2^-F PWM)
    hi = min(out_max, 16383), lo = max(out_min, -16384)
    u0 = (P + I + D + FF) >> F
    anti-windup: I is frozen while u0 > hi and inc > 0, or u0 < lo and inc < 0
    I' = clamp(I (+ inc), int_min << F, int_max << F)
    out = clamp((P + I' + D + FF) >> F, lo, hi)

Direct-PWM mode: ``out = clamp(sp, lo, hi)`` and the state is cleared.  A mode change, a
disabled motor, an absent board or the 'zero' safe state clears the state (I = 0, not primed).
"""
from dataclasses import dataclass, replace

__all__ = ["POSITION", "VELOCITY", "DISPLACEMENT", "PWM", "PIDParams", "PIDState", "pid_step",
           "sat", "s16", "s32"]

POSITION, VELOCITY, DISPLACEMENT, PWM = 0, 1, 2, 3
PWM_MAX, PWM_MIN = 16383, -16384       # the wire carries 15-bit two's complement
S32_MAX, S32_MIN = (1 << 31) - 1, -(1 << 31)


def sat(v, lo, hi):
    """Clamp: the upper bound first, so ``lo`` wins if ``lo > hi`` (as in the hardware)."""
    return max(lo, min(hi, v))


def s16(v):
    v &= 0xFFFF
    return v - 0x10000 if v & 0x8000 else v


def s32(v):
    v &= 0xFFFFFFFF
    return v - (1 << 32) if v & 0x80000000 else v


@dataclass(frozen=True)
class PIDParams:
    """Per-motor inputs of one run (signed ints in their register widths)."""
    mode: int = POSITION
    sp: int = 0          # s32
    kp: int = 0          # s16
    ki: int = 0          # s16
    kd: int = 0          # s16
    kff: int = 0         # s16
    deadband: int = 0    # u16
    out_max: int = 4000  # s16
    out_min: int = -4000
    int_max: int = 4000  # s16, PWM units
    int_min: int = -4000


@dataclass(frozen=True)
class PIDState:
    integ: int = 0       # integral, 2^-F PWM units
    last_err: int = 0
    primed: bool = False
    mode: int = POSITION


def pid_step(p, position, velocity, displacement, st, frac_bits=8):
    """One run.  Returns ``(out, saturated, new_state)``."""
    if st.mode != p.mode:
        st = PIDState(mode=p.mode)
    hi = min(p.out_max, PWM_MAX)
    lo = max(p.out_min, PWM_MIN)
    if p.mode == PWM:
        out = sat(p.sp, lo, hi)
        return out, out != p.sp, PIDState(mode=p.mode)
    pv = {POSITION: position, VELOCITY: velocity, DISPLACEMENT: displacement}[p.mode]
    err = sat(p.sp - pv, S32_MIN, S32_MAX)
    derr = sat(err - st.last_err, S32_MIN, S32_MAX) if st.primed else 0
    in_db = abs(err) < p.deadband
    pt = 0 if in_db else p.kp * err
    dt = 0 if in_db else p.kd * derr
    inc = 0 if in_db else p.ki * err
    ff = p.kff * p.sp
    u0 = (pt + st.integ + dt + ff) >> frac_bits
    hold = (u0 > hi and inc > 0) or (u0 < lo and inc < 0)
    integ = sat(st.integ + (0 if hold else inc), p.int_min << frac_bits, p.int_max << frac_bits)
    u = (pt + integ + dt + ff) >> frac_bits
    out = sat(u, lo, hi)
    return out, out != u, replace(st, integ=integ, last_err=err, primed=True)
