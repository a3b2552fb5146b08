"""Ethernet POWERLINK real-time gateware (see docs/powerlink_rt.md).

PHY (:mod:`.rmii`) -> cores (:mod:`.cn_responder`, :mod:`.mn_timer`) -> network model
(:mod:`.hub`, :mod:`.network`; its Verilator runner is sim/powerlink/vsim.py); pure-Python reference
(:mod:`.frames`), frame tap (:mod:`.tap`) and pcap writer (:mod:`.pcap`).
"""
from .rmii import RMIIRx, RMIITx, RMIISignature, RxBytesSignature
from .cn_responder import CNResponder, CNNode
from .mn_timer import MNTimer, MNNode
from .hub import Hub
from .network import PLNetwork

__all__ = ["RMIIRx", "RMIITx", "RMIISignature", "RxBytesSignature", "CNResponder", "CNNode",
           "MNTimer", "MNNode", "Hub", "PLNetwork"]
