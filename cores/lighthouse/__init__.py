"""HTC Vive lighthouse v1 decoder gateware (see docs/lighthouse.md).

PHY (:mod:`.phy`) -> core (:mod:`.sync`, :mod:`.collector`, :mod:`.ootx`) -> frontends
(:mod:`.top` CSRs + FIFO, :mod:`.uart`, :mod:`.esp`).
"""
from .timing import LighthouseTiming
from .collector import HitWord
from .regs import lighthouse_regs
from .top import Lighthouse

__all__ = ["Lighthouse", "LighthouseTiming", "HitWord", "lighthouse_regs"]
