"""The pulse schedule: THE light-on-the-sensor-pins format shared by every lighthouse test.

A schedule is a list of pulses ``(start, sensor, length)`` in cycles of the gateware clock
(``clk_hz``, 50 MHz by default): sensor line ``sensor`` is high for cycles
``start <= c < start + length``.  Text form (read by the Verilator C++ harness too)::

    # LHPS 1 clk_hz=50000000 sensors=32 cycles=400000000
    <start> <sensor> <length>
    ...

one pulse per line, sorted by ``start``, integers, ``#`` lines are comments.  Overlapping
pulses of one sensor are merged (:meth:`PulseSchedule.normalised`) before use.
"""
import numpy as np

__all__ = ["PulseSchedule"]

_DT = np.dtype([("start", np.int64), ("sensor", np.int32), ("length", np.int64)])


class PulseSchedule:
    """Pulses on ``sensors`` lines over ``cycles`` cycles at ``clk_hz``."""

    def __init__(self, pulses=(), sensors=1, cycles=None, clk_hz=50e6):
        arr = np.array([tuple(p) for p in pulses], dtype=_DT) if not isinstance(pulses, np.ndarray) \
            else pulses.astype(_DT)
        if len(arr) and (arr["length"].min() < 1 or arr["start"].min() < 0):
            raise ValueError("pulses need start >= 0 and length >= 1")
        if len(arr) and arr["sensor"].max() >= sensors:
            raise ValueError(f"pulse on sensor {int(arr['sensor'].max())} but sensors={sensors}")
        self.pulses = np.sort(arr, order=["start", "sensor"])
        self.sensors = sensors
        self.clk_hz = clk_hz
        end = int((self.pulses["start"] + self.pulses["length"]).max()) if len(arr) else 0
        self.cycles = max(end + 1, cycles or 0)

    def __len__(self):
        return len(self.pulses)

    def normalised(self):
        """The same light with overlapping or touching pulses of a sensor merged."""
        out = []
        for s in range(self.sensors):
            p = self.pulses[self.pulses["sensor"] == s]
            cur = None
            for st, _, ln in p:
                st, en = int(st), int(st + ln)
                if cur and st <= cur[1]:
                    cur[1] = max(cur[1], en)
                else:
                    if cur:
                        out.append((cur[0], s, cur[1] - cur[0]))
                    cur = [st, en]
            if cur:
                out.append((cur[0], s, cur[1] - cur[0]))
        return PulseSchedule(out, self.sensors, self.cycles, self.clk_hz)

    def edges(self):
        """``[(cycle, sensor, level)]`` sorted by cycle (falls before rises at one cycle)."""
        p = self.normalised().pulses
        ev = [(int(s), int(n), 1) for s, n, _ in p] + [(int(s + l), int(n), 0) for s, n, l in p]
        ev.sort(key=lambda e: (e[0], e[2]))
        return ev

    def shifted(self, cycles):
        p = self.pulses.copy()
        p["start"] += cycles
        return PulseSchedule(p, self.sensors, self.cycles + cycles, self.clk_hz)

    def save(self, path):
        with open(path, "w") as f:
            f.write(f"# LHPS 1 clk_hz={int(self.clk_hz)} sensors={self.sensors} cycles={self.cycles}\n")
            np.savetxt(f, np.stack([self.pulses["start"], self.pulses["sensor"],
                                    self.pulses["length"]], axis=1), fmt="%d")

    @classmethod
    def load(cls, path):
        head = open(path).readline().split()
        if head[:3] != ["#", "LHPS", "1"]:
            raise ValueError(f"{path}: not a pulse schedule (header {head!r})")
        kv = dict(x.split("=") for x in head[3:])
        data = np.loadtxt(path, dtype=np.int64, comments="#", ndmin=2)
        arr = np.zeros(len(data), dtype=_DT)
        if len(data):
            arr["start"], arr["sensor"], arr["length"] = data[:, 0], data[:, 1], data[:, 2]
        return cls(arr, int(kv["sensors"]), int(kv["cycles"]), float(kv["clk_hz"]))
