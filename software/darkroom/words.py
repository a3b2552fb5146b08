"""The 32-bit FPGA lighthouse result word: the single definition of the contract.

Layout (thesis Fig. 3.7, the project's gateware contract)::

    bit 31     station   0 = A (libsurvive lh0), 1 = B (lh1)
    bit 30     axis      0 = horizontal sweep (azimuth), 1 = vertical sweep (elevation)
    bit 29     valid     1 = sweep time inside the valid window
    bits 28-19 sensor    sensor id 0..1023
    bits 18-0  ticks     sweep time in 50 MHz ticks since the sweeping station's sync

The gateware side is meant to import the field constants below rather than retype them.
"""
from __future__ import annotations

import numpy as np

CLOCK_HZ = 50_000_000
#: ticks per half rotor turn (8.333 ms at 60 Hz): angle pi corresponds to this many ticks
TICKS_PER_HALF_TURN = CLOCK_HZ / 120.0  # 416666.67
#: the gateware's valid window (thesis 3.4.1): about 6.5 .. 172.8 degrees
VALID_TICKS_MIN = 15_000
VALID_TICKS_MAX = 400_000

TICKS_SHIFT, TICKS_BITS = 0, 19
SENSOR_SHIFT, SENSOR_BITS = 19, 10
VALID_SHIFT = 29
AXIS_SHIFT = 30
STATION_SHIFT = 31

TICKS_MASK = (1 << TICKS_BITS) - 1
SENSOR_MASK = (1 << SENSOR_BITS) - 1
MAX_SENSOR_ID = SENSOR_MASK


def ticks_to_angle(ticks):
    """Sweep ticks (50 MHz, since sync) -> centred angle in rad (0 = station's optical axis)."""
    return np.asarray(ticks, dtype=np.float64) * np.pi / TICKS_PER_HALF_TURN - np.pi / 2


def angle_to_ticks(angle):
    """Centred angle in rad -> nearest whole 50 MHz tick count (inverse of ticks_to_angle)."""
    return np.rint((np.asarray(angle, dtype=np.float64) + np.pi / 2) * TICKS_PER_HALF_TURN / np.pi).astype(np.int64)


def encode(ticks, sensor, axis, station, valid=1):
    """Pack fields (scalars or arrays) into uint32 words; raises ValueError on out-of-range fields."""
    ticks, sensor, axis, station, valid = (np.asarray(v, dtype=np.int64) for v in (ticks, sensor, axis, station, valid))
    for name, v, hi in (("ticks", ticks, TICKS_MASK), ("sensor", sensor, SENSOR_MASK),
                        ("axis", axis, 1), ("station", station, 1), ("valid", valid, 1)):
        if np.any((v < 0) | (v > hi)):
            raise ValueError(f"{name} out of range 0..{hi}: {v[(v < 0) | (v > hi)].ravel()[:3].tolist()}")
    w = (ticks << TICKS_SHIFT) | (sensor << SENSOR_SHIFT) | (valid << VALID_SHIFT) \
        | (axis << AXIS_SHIFT) | (station << STATION_SHIFT)
    return w.astype(np.uint32)


def decode(words):
    """Split uint32 words into a dict of int arrays: ticks, sensor, valid, axis, station."""
    w = np.asarray(words, dtype=np.uint32).astype(np.int64)
    return {
        "ticks": (w >> TICKS_SHIFT) & TICKS_MASK,
        "sensor": (w >> SENSOR_SHIFT) & SENSOR_MASK,
        "valid": (w >> VALID_SHIFT) & 1,
        "axis": (w >> AXIS_SHIFT) & 1,
        "station": (w >> STATION_SHIFT) & 1,
    }


def in_window(ticks):
    """True where the tick count lies in the gateware's valid window (exclusive bounds)."""
    t = np.asarray(ticks)
    return (t > VALID_TICKS_MIN) & (t < VALID_TICKS_MAX)
