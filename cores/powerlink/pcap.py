"""Standard pcap (v2.4, linktype 1 Ethernet) from tapped frames, for tshark/Wireshark.

Timestamps come from the clock count of each frame's first preamble di-bit at ``clk_hz``
(50 MHz RMII: 20 ns resolution, written as microseconds + the nanosecond remainder lost);
the FCS is stripped, as captures from a NIC usually are.
"""
import struct

__all__ = ["write_pcap"]


def write_pcap(path, frames, clk_hz=50e6, strip_fcs=True):
    """Write ``frames`` (objects with ``start`` clocks and ``data`` bytes incl. FCS, or
    ``(start, data)`` tuples) to ``path``; returns the number of records."""
    n = 0
    with open(path, "wb") as f:
        f.write(struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, 1))
        for fr in frames:
            start, data = (fr.start, fr.data) if hasattr(fr, "data") else fr
            data = bytes(data[:-4] if strip_fcs else data)
            us = int(start * 1e6 // clk_hz)
            f.write(struct.pack("<IIII", us // 1000000, us % 1000000, len(data), len(data)))
            f.write(data)
            n += 1
    return n
