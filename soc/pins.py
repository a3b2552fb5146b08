"""Pin plan of the DE10-Nano GPIO headers: which header pin carries which signal.

The plan is computed from the build options before anything is generated, so a build that
needs more pins than the headers have, or two signals on one pin, is refused with a message
naming the signals.  The same plan produces the platform resources, the README table and
``pinout.md`` in the build folder.

Allocation (why this order): the RMII PHY needs its 50 MHz reference clock on a pin next to
its data pins, so it takes GPIO_1[0..9] first (a DP83848 breakout plugs there, as in the
thesis); the MN's host port (``host_ethernet``, issue 15: a second RMII PHY for the PC,
apart from the POWERLINK segment) takes the next ten, GPIO_1[10..19] (JP7 pins 13..22, its
breakout powered from JP7 pins 29/30); MyoControl SPI buses follow on GPIO_0 (one
SCK/MOSI/MISO triple plus one slave select per board, bus after bus); lighthouse sensors fill
the remaining pins; the ESP8266 bridge takes three pins (SCK, MOSI, CS; the ESP never
answers) after them.  What does not fit on GPIO_0 continues on GPIO_1 after the PHYs.

``--pin SIGNAL=HEADER:INDEX`` moves that signal only: the others keep their default pins.  A
signal whose pin an override takes moves to the pin the overridden signal left (or, if that
is taken too, the first unused pin), and :meth:`PinPlan.move_report` names it; a pin of an
RMII PHY breakout is never taken silently (refused: the breakout's wiring is fixed).

Header pin numbers (``connector_pin``): each 2x20 header (GPIO_0 = JP1, GPIO_1 = JP7) has
GPIO[0..9] on pins 1..10, 5 V on 11, GND on 12, GPIO[10..25] on 13..28, 3.3 V on 29, GND on
30 and GPIO[26..35] on 31..40 (Terasic DE10-Nano user manual, GPIO expansion headers).
"""
from dataclasses import dataclass, field

from targets.de10nano_platform import HEADERS

__all__ = ["PinError", "PinPlan", "plan_pins", "parse_pin_override", "connector_pin",
           "POWER_PINS", "PULL_UP_SUBSIGNALS"]

# The header's non-I/O pins: connector pin -> what it carries.
POWER_PINS = {11: "5 V", 12: "GND", 29: "3.3 V", 30: "GND"}
# Inputs the cores expect high when nothing drives them: MyoControl reads an unplugged board
# as all-ones MISO words ("absent"), which needs the FPGA's weak pull-up on MISO.
PULL_UP_SUBSIGNALS = ("miso",)

RMII_SIGNALS = ["ref_clk", "crs_dv", "rx_data0", "rx_data1", "tx_en", "tx_data0", "tx_data1",
                "mdc", "mdio", "rst_n"]
# The two RMII PHYs: signal prefix -> (platform resource, default header, first index, what).
# The POWERLINK PHY's resource name is the one LiteX's RMII examples use; the host port's
# prefix is its clock domains' (soc/hostport.py renames eth_rx/eth_tx to hosteth_rx/_tx).
RMII_PHYS = {
    "eth": ("rmii_eth", "gpio1", 0, "RMII PHY breakout"),
    "hosteth": ("rmii_hosteth", "gpio1", len(RMII_SIGNALS), "host port's RMII PHY breakout"),
}


class PinError(ValueError):
    """A pin plan that cannot be built; the message names the signals and pins."""


def _all_pins():
    return [(h, i) for h in ("gpio0", "gpio1") for i in range(len(HEADERS[h]))]


def connector_pin(index):
    """GPIO index 0..35 -> pin 1..40 of the 2x20 header (skipping the power pins)."""
    if not 0 <= index < 36:
        raise ValueError(f"GPIO index {index!r} not in 0..35")
    return index + 1 + (2 if index >= 10 else 0) + (2 if index >= 26 else 0)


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
    default: dict = field(default_factory=dict)  # the allocation without --pin overrides
    moves: list = field(default_factory=list)    # (signal, from, to, displaced by) of --pin

    def move_report(self):
        """One line per signal that a --pin override pushed off its pin (empty if none)."""
        return [f"--pin {by}={_arg(self.assign[by])} displaced {sig}: {_name(old)} -> "
                f"{_name(new)}" for sig, old, new, by in self.moves]

    @property
    def has_ethernet(self):
        return "eth_ref_clk" in self.assign

    @property
    def has_host_ethernet(self):
        """The MN's host port PHY (second RMII PHY) is in the plan."""
        return "hosteth_ref_clk" in self.assign

    def fpga_pin(self, signal):
        h, i = self.assign[signal]
        return HEADERS[h][i]

    def resources(self):
        """``(name, number, [(subsignal, [FPGA pin])])`` for ``Platform.add_pin_plan``."""
        out = []
        for name, number, subs in self.groups:
            out.append((name, number, [(s, [self.fpga_pin(x) for x in sigs]) for s, sigs in subs]))
        return out

    def markdown(self, board_rows=()):
        """The pin table: header signals with their connector pin, each header's power pins,
        then ``board_rows`` ``(signal, board connector, FPGA pin, note)`` (UART, LEDs...)."""
        jp = {"gpio0": "JP1", "gpio1": "JP7"}
        rows = ["| signal | header pin | connector pin | FPGA pin | note |",
                "|---|---|---|---|---|"]
        moved = {sig: by for sig, _, _, by in self.moves}
        for sig, (h, i) in self.assign.items():
            note = ("moved by --pin " + moved[sig] if sig in moved else
                    "weak pull-up" if sig.rsplit("_", 1)[-1] in PULL_UP_SUBSIGNALS else "")
            rows.append(f"| {sig} | {h.upper()}[{i}] | {jp[h]} pin {connector_pin(i)} | "
                        f"{HEADERS[h][i]} | {note} |")
        for h in ("gpio0", "gpio1"):
            for p, what in POWER_PINS.items():
                rows.append(f"| {what} | - | {jp[h]} pin {p} | - | power |")
        for sig, where, pin, note in board_rows:
            rows.append(f"| {sig} | - | {where} | {pin} | {note} |")
        return "\n".join(rows) + "\n"


def _rmii_group(prefix):
    """The platform resource of one RMII PHY; LiteEth's RMII pads carry rx_data/tx_data as
    2-bit subsignals."""
    subs = []
    for s in RMII_SIGNALS:
        base = s.rstrip("01")
        if subs and subs[-1][0] == base:
            subs[-1][1].append(f"{prefix}_{s}")
        else:
            subs.append((base, [f"{prefix}_{s}"]))
    return (RMII_PHYS[prefix][0], 0, subs)


def plan_pins(spi_buses=0, boards_per_bus=0, sensors=0, ethernet=False, esp_bridge=False,
              overrides=(), host_ethernet=False):
    """Allocate header pins; raises :class:`PinError` naming what does not fit or clashes.

    ``host_ethernet``: the MN's host port, a second RMII PHY (signals ``hosteth_*``,
    resource ``rmii_hosteth``); only beside the first one (``ethernet``)."""
    if host_ethernet and not ethernet:
        raise PinError("the host port's RMII PHY (host_ethernet) is the MN's second Ethernet "
                       "port: it needs the first one (ethernet=True, the POWERLINK PHY)")
    wanted = []  # (group name, number, [(subsignal, [signal names])])
    phys = [p for p, on in (("eth", ethernet), ("hosteth", host_ethernet)) if on]
    for prefix in phys:
        wanted.append(_rmii_group(prefix))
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
        counts = (f"{len(RMII_SIGNALS) * len(phys)} RMII, {spi_buses} SPI bus(es) x (3 + "
                  f"{boards_per_bus} slave selects) = {spi_buses * (3 + boards_per_bus)}, "
                  f"{sensors} lighthouse sensors + {int(bool(sensors))} OOTX UART, {3 * esp_bridge} ESP8266")
        raise PinError(f"the options need {len(signals)} header pins but the DE10-Nano's GPIO "
                       f"headers have {total} ({counts})")

    plan = PinPlan(groups=wanted, spi_buses=spi_buses, boards_per_bus=boards_per_bus,
                   sensors=sensors)
    plan.default = _default_allocation(signals, phys)
    plan.assign = _apply_overrides(plan, signals, overrides)
    return plan


def _default_allocation(signals, phys):
    """Signal -> pin without overrides: the RMII PHYs (``phys``: their prefixes, in signal
    order) on their breakout pins (:data:`RMII_PHYS`), the rest packed in order."""
    rmii = []
    for prefix in phys:
        _, header, first, _ = RMII_PHYS[prefix]
        rmii += [(header, first + i) for i in range(len(RMII_SIGNALS))]
    free = rmii + [p for p in _all_pins() if p not in rmii]
    return dict(zip(signals, free))


def _breakout(signal):
    """The RMII breakout a signal belongs to: ``(description, "GPIO1[a..b]")`` or None."""
    prefix = signal.split("_", 1)[0]
    if prefix not in RMII_PHYS:
        return None
    _, header, first, what = RMII_PHYS[prefix]
    return what, f"{header.upper()}[{first}..{first + len(RMII_SIGNALS) - 1}]"


def _apply_overrides(plan, signals, overrides):
    """Move each overridden signal to its pin and nothing else; a signal displaced from that
    pin goes to the pin its displacer left (or the first unused pin) and is recorded in
    ``plan.moves``.  The RMII breakout's pins are wired to the PHY: displacing one of them
    is refused rather than silently rewiring the PHY (either PHY)."""
    wanted = {}
    for text in overrides:
        sig, loc = parse_pin_override(text) if isinstance(text, str) else text
        if sig not in signals:
            have = f"signals: {signals[0]} .. {signals[-1]}" if signals else "it has no header signals"
            raise PinError(f"--pin {sig}=...: no signal {sig!r} in this build ({have})")
        if sig in wanted:
            raise PinError(f"--pin: {sig} assigned twice")
        other = next((s for s, l in wanted.items() if l == loc), None)
        if other is not None:
            raise PinError(f"--pin: {sig} and {other} both assigned to {_name(loc)}")
        wanted[sig] = loc
    assign = dict(plan.default)
    assign.update(wanted)
    by_pin = {loc: sig for sig, loc in wanted.items()}
    displaced = [(s, by_pin[loc]) for s, loc in plan.default.items()
                 if s not in wanted and loc in by_pin]
    for sig, by in displaced:
        breakout = _breakout(sig)
        if breakout:
            raise PinError(f"--pin {by}={_arg(wanted[by])}: {_name(wanted[by])} carries {sig} "
                           f"of the {breakout[0]} ({breakout[1]}); choose a free pin, or move "
                           f"{sig} too with its own --pin")
    used = {loc for s, loc in assign.items() if s not in dict(displaced)}
    unused = [p for p in _all_pins() if p not in used]
    for sig, by in displaced:
        vacated = plan.default[by]
        # Never empty: every override vacates its default pin.
        new = vacated if vacated in unused else unused[0]
        unused.remove(new)
        assign[sig] = new
        plan.moves.append((sig, plan.default[sig], new, by))
    return assign


def _name(loc):
    return f"{loc[0].upper()}[{loc[1]}]"


def _arg(loc):
    return f"{loc[0]}:{loc[1]}"
