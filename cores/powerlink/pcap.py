"""Standard pcap (v2.4, linktype 1 Ethernet) from tapped frames, for tshark/Wireshark.

Timestamps come from the clock count of each frame's first preamble di-bit at ``clk_hz``
(50 MHz RMII: 20 ns resolution, written as microseconds + the nanosecond remainder lost);
the FCS is stripped, as captures from a NIC usually are.
"""
import struct

__all__ = ["write_pcap", "read_pcap"]

_NS_MAGIC = 0xA1B23C4D
_FCS_FLAG = (1 << 26) | (2 << 28)      # link-type bits: every record ends in a 4-byte FCS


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


def read_pcap(path, clk_hz=50e6):
    """Frames of a pcap written by the ``pcaptap`` sim module (nanosecond timestamps = clock
    of the first preamble di-bit, FCS included and flagged in the link type) as
    :class:`~.tap.Frame` objects with ``start`` in clocks.  Raises ValueError on anything
    else, naming what is wrong."""
    from .tap import Frame
    with open(path, "rb") as f:
        raw = f.read()
    if len(raw) < 24:
        raise ValueError(f"{path}: {len(raw)} bytes, not a pcap file")
    magic, _, _, _, _, _, link = struct.unpack("<IHHiIII", raw[:24])
    if magic != _NS_MAGIC or link != 1 | _FCS_FLAG:
        raise ValueError(f"{path}: magic 0x{magic:08x} / link type 0x{link:08x}, expected "
                         f"0x{_NS_MAGIC:08x} / 0x{1 | _FCS_FLAG:08x} (pcaptap)")
    frames, at = [], 24
    while at + 16 <= len(raw):
        sec, ns, incl, orig = struct.unpack("<IIII", raw[at:at + 16])
        data = raw[at + 16:at + 16 + incl]
        if len(data) < incl:
            break                      # the model was stopped while writing: last record cut
        start = round((sec * 10**9 + ns) * clk_hz / 1e9)
        frames.append(Frame(start, None, data, 32 + 4 * len(data)))
        at += 16 + incl
    return frames
