"""Pin plan of the DE10-Nano GPIO headers: which header pin carries which signal.

The plan is computed from the build options before anything is generated, so a build that
needs more pins than the headers have, or two signals on one pin, is refused with a message
naming the signals.  The same plan produces the platform resources, the README table and
``pinout.md`` in the build folder.

Allocation (why this order): the RMII PHY needs its 50 MHz reference clock on a pin next to
its data pins, so it takes GPIO_1[0..9] first (a DP83848 breakout plugs there, as in the
thesis); MyoControl SPI buses follow on GPIO_0 (one SCK/MOSI/MISO triple plus one slave select
per board, bus after bus); lighthouse sensors fill the remaining pins; the ESP8266 bridge
takes three pins (SCK, MOSI, CS; the ESP never answers) after them.
"""
from dataclasses import dataclass, field

from targets.de10nano_platform import HEADERS

__all__ = ["PinError", "PinPlan", "plan_pins", "parse_pin_override"]

RMII_SIGNALS = ["ref_clk", "crs_dv", "rx_data0", "rx_data1", "tx_en", "tx_data0", "tx_data1",
                "mdc", "mdio", "rst_n"]


class PinError(ValueError):
    """A pin plan that cannot be built; the message names the signals and pins."""


def _all_pins():
    return [(h, i) for h in ("gpio0", "gpio1") for i in range(len(HEADERS[h]))]


def parse_pin_override(text):
    """``"myo0_sck=gpio0:5"`` -> ``("myo0_sck", ("gpio0", 5))``; errors name the bad text."""
    try:
        sig, loc = text.split("=")
        header, index = loc.split(":")
        index = int(index)
    except ValueError:
        raise PinError(f"--pin {text!r}: expected SIGNAL=HEADER:INDEX, e.g. myo0_sck=gpio0:5")
    if header not in HEADERS:
        raise PinError(f"--pin {text!r}: unknown header {header!r} (have {', '.join(HEADERS)})")
    if not 0 <= index < len(HEADERS[header]):
        raise PinError(f"--pin {text!r}: index {index} not in 0..{len(HEADERS[header]) - 1}")
    return sig.strip(), (header, index)


@dataclass
class PinPlan:
    """Signal name -> (header, index); groups keep resource order for the platform."""
    assign: dict = field(default_factory=dict)
    groups: list = field(default_factory=list)   # (resource, number, [(subsignal, [signal])])
    spi_buses: int = 0
    boards_per_bus: int = 0
    sensors: int = 0

    def fpga_pin(self, signal):
        h, i = self.assign[signal]
        return HEADERS[h][i]

    def resources(self):
        """``(name, number, [(subsignal, [FPGA pin])])`` for ``Platform.add_pin_plan``."""
        out = []
        for name, number, subs in self.groups:
            out.append((name, number, [(s, [self.fpga_pin(x) for x in sigs]) for s, sigs in subs]))
        return out

    def markdown(self):
        rows = ["| signal | header pin | FPGA pin |", "|---|---|---|"]
        for sig, (h, i) in self.assign.items():
            rows.append(f"| {sig} | {h.upper()}[{i}] | {HEADERS[h][i]} |")
        return "\n".join(rows) + "\n"


def plan_pins(spi_buses=0, boards_per_bus=0, sensors=0, ethernet=False, esp_bridge=False,
              overrides=()):
    """Allocate header pins; raises :class:`PinError` naming what does not fit or clashes."""
    wanted = []  # (group name, number, [(subsignal, [signal names])])
    if ethernet:
        # LiteEth's RMII pads carry rx_data/tx_data as 2-bit subsignals.
        subs = []
        for s in RMII_SIGNALS:
            base = s.rstrip("01")
            if subs and subs[-1][0] == base:
                subs[-1][1].append(f"eth_{s}")
            else:
                subs.append((base, [f"eth_{s}"]))
        wanted.append(("rmii_eth", 0, subs))
    for b in range(spi_buses):
        wanted.append(("myo_spi", b, [("sck", [f"myo{b}_sck"]), ("mosi", [f"myo{b}_mosi"]),
                                      ("miso", [f"myo{b}_miso"]),
                                      ("ss_n", [f"myo{b}_ss{n}_n" for n in range(boards_per_bus)])]))
    if sensors:
        # The OOTX UART bridge's TX goes with the sensors (thesis: frames to a host UART).
        wanted.append(("lighthouse", 0, [("sensors", [f"lh_sensor{s}" for s in range(sensors)]),
                                         ("uart_tx", ["lh_uart_tx"])]))
    if esp_bridge:
        if not sensors:
            raise PinError("--esp-bridge forwards lighthouse results: it needs --sensors >= 1")
        wanted.append(("esp_spi", 0, [("sck", ["esp_sck"]), ("mosi", ["esp_mosi"]),
                                      ("cs_n", ["esp_cs_n"])]))

    signals = [sig for _, _, subs in wanted for _, sigs in subs for sig in sigs]
    total = len(_all_pins())
    if len(signals) > total:
        counts = (f"{len(RMII_SIGNALS) * ethernet} RMII, {spi_buses} SPI bus(es) x (3 + "
                  f"{boards_per_bus} slave selects) = {spi_buses * (3 + boards_per_bus)}, "
                  f"{sensors} lighthouse sensors + {int(bool(sensors))} OOTX UART, {3 * esp_bridge} ESP8266")
        raise PinError(f"the options need {len(signals)} header pins but the DE10-Nano's GPIO "
                       f"headers have {total} ({counts})")

    plan = PinPlan(groups=wanted, spi_buses=spi_buses, boards_per_bus=boards_per_bus,
                   sensors=sensors)
    taken = {}
    for text in overrides:
        sig, loc = parse_pin_override(text) if isinstance(text, str) else text
        if sig not in signals:
            raise PinError(f"--pin {sig}=...: no signal {sig!r} in this build "
                           f"(signals: {signals[0]} .. {signals[-1]})")
        if loc in taken:
            raise PinError(f"--pin: {sig} and {taken[loc]} both assigned to "
                           f"{loc[0].upper()}[{loc[1]}]")
        if sig in plan.assign:
            raise PinError(f"--pin: {sig} assigned twice")
        taken[loc] = sig
        plan.assign[sig] = loc

    free = [p for p in _all_pins() if p not in taken]
    if ethernet:  # keep the PHY on GPIO_1[0..9] unless overridden
        rmii = [("gpio1", i) for i in range(10)]
        free = [p for p in rmii if p not in taken] + [p for p in free if p not in rmii]
    for sig in signals:
        if sig in plan.assign:
            continue
        if not free:
            raise PinError(f"no free header pin left for {sig} after the --pin overrides")
        plan.assign[sig] = free.pop(0)
    # Keep signal order (not override order) in the table.
    plan.assign = {s: plan.assign[s] for s in signals}
    return plan
