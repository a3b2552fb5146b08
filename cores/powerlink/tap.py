"""Frame tap: turns per-clock RMII samples (``tx_en``, ``txd``) of one or more hub ports into
frames ``(start_clock, port, bytes after the SFD incl. FCS)``.

Used by the Amaranth-simulator tests on the pins, and to parse the Verilator harness' frame
records (which does the same decoding in C++).  It decodes di-bits exactly as a receiver
does: preamble skipped up to the SFD 0xD5, bytes LSB di-bit first.
"""

__all__ = ["DibitDecoder", "FrameTap", "Frame"]


class Frame:
    """One frame on the wire: ``start`` (clock of the first preamble di-bit), ``port``,
    ``data`` (bytes after the SFD, FCS included), ``dibits`` (frame length on the wire)."""

    __slots__ = ("start", "port", "data", "dibits")

    def __init__(self, start, port, data, dibits):
        self.start, self.port, self.data, self.dibits = start, port, bytes(data), dibits

    @property
    def end(self):
        """Clock after the last di-bit."""
        return self.start + self.dibits

    def __repr__(self):
        return f"Frame(start={self.start}, port={self.port}, len={len(self.data)})"


class DibitDecoder:
    """Feed ``sample(clock, en, dibit)`` once per clock; finished frames go to ``frames``."""

    def __init__(self, port=0, frames=None):
        self.port = port
        self.frames = [] if frames is None else frames
        self._on = False

    def sample(self, clock, en, dibit):
        if en:
            if not self._on:
                self._on, self._start, self._dibits = True, clock, []
            self._dibits.append(dibit)
        elif self._on:
            self._on = False
            self.frames.append(decode(self._start, self.port, self._dibits))


def decode(start, port, dibits):
    """Frame from the list of di-bits of one carrier period (preamble included)."""
    hunt, i = 0, 0
    while i < len(dibits):
        hunt = (hunt >> 2) | (dibits[i] << 6)
        i += 1
        if hunt == 0xD5:
            break
    body = dibits[i:]
    out = bytearray()
    for k in range(0, len(body) - 3, 4):
        out.append(body[k] | body[k + 1] << 2 | body[k + 2] << 4 | body[k + 3] << 6)
    return Frame(start, port, out, len(dibits))


class FrameTap:
    """Decoders for ``n`` ports sharing one frame list (sorted by start clock on read)."""

    def __init__(self, n):
        self._frames = []
        self.ports = [DibitDecoder(p, self._frames) for p in range(n)]

    @property
    def frames(self):
        return sorted(self._frames, key=lambda f: (f.start, f.port))
