"""RX capture registers of an RMII PHY on the board (the DE10-Nano's breakouts).

Why: the FPGA forwards the PHY's 50 MHz reference clock (sys inverted, LiteEth's DDIO output),
and with the DP83848's worst case (RXD valid 2..14 ns after its clock edge, 2..5 ns of
forwarding, 0.1..1 ns of trace) the data is stable only 30..34.1 ns after the sys edge that
launched the clock: no sys edge is inside that window (soc/quartus.py rmii_budget: -5.9 ns).
RXD and CRS_DV are therefore first taken by a register on a PLL output phase-shifted to the
window's centre (soc/quartus.py RX_CAPTURE: 12.05 ns after sys rising, +-2.05 ns), in the I/O
cell (FAST_INPUT_REGISTER); the sys registers behind it (LiteEth's RX, the POWERLINK assists)
sample that register 7.95 ns after it changed, a path inside the chip that Quartus times like
any other (the capture clock is in sys's clock group). No sys cycle is added: the sys edge
that takes the data is the one that would have taken it from the pins (at 40 ns)."""
from migen import Signal

__all__ = ["CAPTURE_DOMAIN", "capture_rx"]

CAPTURE_DOMAIN = "rmii_rx"     # its clock net is soc/quartus.py RX_CAPTURE_CLOCK


class _Pads:
    """The pads of an RMII PHY with RXD/CRS_DV replaced by their capture registers."""


def capture_rx(module, pads, cd=CAPTURE_DOMAIN):
    """``pads`` (a platform RMII resource) as seen through capture registers in domain ``cd``
    (added to ``module``); every other subsignal is the pad itself."""
    out = _Pads()
    for name, *_ in pads.layout:
        setattr(out, name, getattr(pads, name))
    out.rx_data = Signal(len(pads.rx_data), reset_less=True)
    out.crs_dv = Signal(reset_less=True)
    sync = getattr(module.sync, cd)
    sync += [out.rx_data.eq(pads.rx_data), out.crs_dv.eq(pads.crs_dv)]
    return out
