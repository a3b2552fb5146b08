"""POWERLINK frames in pure Python: the reference the gateware is checked against.

Builds and parses SoC, PReq, PRes and SoA as Ethernet frames (offsets from the start of the
frame, multi-byte fields little-endian except the EtherType; see docs/powerlink.md), adds the
FCS with :func:`zlib.crc32` (the independent peer of the gateware CRC), and computes wire
times at 100 Mbit/s.  Used by the unit tests, the bench and the network model's decoder.

The 12-motor process-data mapping is defined here once; ``tests/powerlink_rt`` checks it
against the ``#define``\\ s in ``software/firmware/pl_defs.h``.
"""
import struct
import zlib

__all__ = [
    "ETHERTYPE", "MIN_FRAME", "MAX_FRAME", "MAX_PAYLOAD",
    "MT_SOC", "MT_PREQ", "MT_PRES", "MT_SOA", "MT_ASND",
    "NODE_MN", "NODE_BCAST", "FL_MC", "FL_PS", "FL_MS", "FL_EN", "FL_EA", "FL_ER", "FL_RD",
    "SV_NONE", "SV_IDENT", "SV_UNSPEC", "EPL_VERSION", "ST_OPERATIONAL",
    "MOTORS", "PREQ_MOTOR_BYTES", "PRES_MOTOR_BYTES", "PREQ_PAYLOAD", "PRES_PAYLOAD",
    "HDR", "MAC_SOC", "MAC_PRES", "MAC_SOA", "node_mac",
    "fcs", "with_fcs", "check_fcs", "pad",
    "soc", "preq", "pres", "soa", "parse", "cn_states_since_boot",
    "pack_setpoints", "unpack_setpoints", "pack_feedback", "unpack_feedback",
    "BIT_NS", "IFG_BYTES", "PREAMBLE_BYTES", "wire_time_ns", "min_cycle_us",
    "CN_MTU", "CN_ASYNC_GUARD_NS",
]

ETHERTYPE = 0x88AB
MIN_FRAME = 60          # bytes without FCS; shorter frames are padded with zeros
MAX_FRAME = 1514
MAX_PAYLOAD = 1490

MT_SOC, MT_PREQ, MT_PRES, MT_SOA, MT_ASND = 0x01, 0x03, 0x04, 0x05, 0x06
NODE_MN, NODE_BCAST = 240, 255
FL_MC, FL_PS, FL_MS, FL_EN, FL_EA, FL_ER, FL_RD = 0x80, 0x40, 0x20, 0x10, 0x04, 0x02, 0x01
SV_NONE, SV_IDENT, SV_UNSPEC = 0x00, 0x01, 0xFF     # SoA RequestedServiceID
EPL_VERSION = 0x20
ST_OPERATIONAL = 0xFD

# Motor process data: PReq = 12 x (setpoint i32, mode u8); PRes = 12 x (position i32,
# velocity i16, displacement i16, current i16, status u16), all little-endian.
MOTORS = 12
PREQ_MOTOR_BYTES = 5
PRES_MOTOR_BYTES = 12
PREQ_PAYLOAD = MOTORS * PREQ_MOTOR_BYTES
PRES_PAYLOAD = MOTORS * PRES_MOTOR_BYTES
HDR = 24                # PReq/PRes payload offset

MAC_SOC = bytes([0x01, 0x11, 0x1E, 0x00, 0x00, 0x01])
MAC_PRES = bytes([0x01, 0x11, 0x1E, 0x00, 0x00, 0x02])
MAC_SOA = bytes([0x01, 0x11, 0x1E, 0x00, 0x00, 0x03])
MAC_PREFIX = bytes([0x02, 0x52, 0x42, 0x59, 0x00])   # locally administered, as the firmware


def node_mac(node_id, prefix=MAC_PREFIX):
    """MAC address of a node: the 5-byte prefix + node id (as pl_cn.c does)."""
    if not 0 <= node_id <= 255:
        raise ValueError(f"node_id must be 0..255, not {node_id!r}")
    return bytes(prefix) + bytes([node_id])


def fcs(frame):
    """The 4 FCS bytes of ``frame`` (as transmitted: CRC-32 little-endian)."""
    return struct.pack("<I", zlib.crc32(bytes(frame)))


def pad(frame):
    return bytes(frame) + bytes(max(0, MIN_FRAME - len(frame)))


def with_fcs(frame):
    """Pad to 60 bytes and append the FCS: the bytes after the SFD on the wire."""
    f = pad(frame)
    return f + fcs(f)


def check_fcs(data):
    """True if the last 4 bytes of ``data`` are the FCS of the rest."""
    return len(data) >= 5 and fcs(data[:-4]) == bytes(data[-4:])


def _hdr(dst_mac, src_mac, mtyp, dst_node, src_node):
    return bytearray(bytes(dst_mac) + bytes(src_mac) + struct.pack(">H", ETHERTYPE) +
                     bytes([mtyp, dst_node, src_node]))


def soc(src_mac, net_time_s=0, net_time_ns=0, rel_time_us=0, flags=0):
    f = _hdr(MAC_SOC, src_mac, MT_SOC, NODE_BCAST, NODE_MN)
    f += bytes([0, flags, 0]) + struct.pack("<IIQ", net_time_s, net_time_ns, rel_time_us)
    return bytes(f)


def preq(src_mac, node_id, payload, flags=FL_RD, pdo_version=0, size=None):
    f = _hdr(node_mac(node_id), src_mac, MT_PREQ, node_id, NODE_MN)
    size = len(payload) if size is None else size
    f += bytes([0, flags, 0, pdo_version, 0]) + struct.pack("<H", size) + bytes(payload)
    return bytes(f)


def pres(node_id, payload, nmt_status=ST_OPERATIONAL, flags=0, prrs=0, pdo_version=0):
    f = _hdr(MAC_PRES, node_mac(node_id), MT_PRES, NODE_BCAST, node_id)
    f += bytes([nmt_status, flags, prrs, pdo_version, 0]) + struct.pack("<H", len(payload))
    return bytes(f + bytes(payload))


def soa(src_mac, nmt_status=ST_OPERATIONAL, svid=SV_NONE, target=0, flags=0):
    f = _hdr(MAC_SOA, src_mac, MT_SOA, NODE_BCAST, NODE_MN)
    f += bytes([nmt_status, flags, 0, svid, target, EPL_VERSION])
    return bytes(f)


def parse(frame):
    """Fields of a POWERLINK frame (FCS already stripped, padding allowed); None otherwise."""
    f = bytes(frame)
    if len(f) < 17 or struct.unpack(">H", f[12:14])[0] != ETHERTYPE:
        return None
    d = dict(dst_mac=f[0:6], src_mac=f[6:12], mtyp=f[14], dst=f[15], src=f[16])
    if d["mtyp"] == MT_SOC and len(f) >= 36:
        d.update(flags=f[18], net_time=struct.unpack("<II", f[20:28]),
                 rel_time_us=struct.unpack("<Q", f[28:36])[0])
    elif d["mtyp"] in (MT_PREQ, MT_PRES) and len(f) >= HDR:
        size = struct.unpack("<H", f[22:24])[0]
        d.update(flags=f[18], pdo_version=f[20], size=size, payload=f[HDR:HDR + size])
        if d["mtyp"] == MT_PRES:
            d.update(nmt_status=f[17], prrs=f[19])
    elif d["mtyp"] == MT_SOA and len(f) >= 23:
        d.update(nmt_status=f[17], flags=f[18], svid=f[20], target=f[21], version=f[22])
    return d


def cn_states_since_boot(frames):
    """{CN node id: NMT state of its latest PRes} in captured ``frames`` (pcap records with
    ``.data``), counted from the MN's first IdentRequest SoA among them (a new MN boot): how
    a bench watches a boot without polling the console (which holds the MN firmware up)."""
    last, booted = {}, False
    for f in frames:
        booted = booted or (f.data[14] == MT_SOA and f.data[20] == SV_IDENT)
        if booted and f.data[14] == MT_PRES:
            last[f.data[16]] = f.data[17]
    return last


def pack_setpoints(motors):
    """PReq payload from 12 (setpoint, mode) pairs."""
    if len(motors) != MOTORS:
        raise ValueError(f"need {MOTORS} (setpoint, mode) pairs, not {len(motors)}")
    return b"".join(struct.pack("<iB", sp, mode) for sp, mode in motors)


def unpack_setpoints(payload):
    return [struct.unpack_from("<iB", payload, i * PREQ_MOTOR_BYTES) for i in range(MOTORS)]


def pack_feedback(motors):
    """PRes payload from 12 (position, velocity, displacement, current, status) tuples."""
    if len(motors) != MOTORS:
        raise ValueError(f"need {MOTORS} feedback tuples, not {len(motors)}")
    return b"".join(struct.pack("<ihhhH", *m) for m in motors)


def unpack_feedback(payload):
    return [struct.unpack_from("<ihhhH", payload, i * PRES_MOTOR_BYTES) for i in range(MOTORS)]


# Wire timing at 100 Mbit/s
BIT_NS = 10
PREAMBLE_BYTES = 8      # 7 x 0x55 + SFD 0xD5
IFG_BYTES = 12          # 96 bit times


def wire_time_ns(frame_len):
    """Time a frame of ``frame_len`` bytes (without FCS; padded to 60) occupies the wire,
    including preamble+SFD, FCS and the inter-frame gap, in ns."""
    if not isinstance(frame_len, int) or not 0 <= frame_len <= MAX_FRAME:
        raise ValueError(f"frame_len must be 0..{MAX_FRAME} bytes, not {frame_len!r}")
    return (max(frame_len, MIN_FRAME) + PREAMBLE_BYTES + 4 + IFG_BYTES) * 8 * BIT_NS


CN_MTU = 300            # AsyncMTU a CN reports (DS 301's minimum): its largest async frame
# The CN's async gate guard (cn_responder.CN_ASYNC_GUARD, software/firmware/pl_defs.h): its
# largest async frame with the IFG, plus 2 us for twice the way to the MN and back.
CN_ASYNC_GUARD_NS = wire_time_ns(14 + CN_MTU) + 2000


def min_cycle_us(n_cns, preq_payload=PREQ_PAYLOAD, pres_payload=PRES_PAYLOAD,
                 pres_latency_ns=IFG_BYTES * 8 * BIT_NS, hub_delay_ns=0, async_bytes=0,
                 async_response_ns=0):
    """Smallest cycle the wire allows, in us: SoC, then per CN a PReq, the way to the CN and
    back through the hub (``hub_delay_ns`` each way), the CN's turnaround (PReq end -> PRes
    start at the CN, ``pres_latency_ns``; the part up to one IFG is already in the PReq's
    wire time) and the PRes; then the SoA and an async slot: one async frame of
    ``async_bytes`` (a full MTU is 1514; 0: none), or, if longer, an answer that starts
    ``async_response_ns`` after the SoA's end and must still pass the CN's async gate
    (``CN_ASYNC_GUARD_NS`` before the next SoC) - the MN firmware's budget (`pl mn -a`)."""
    if not isinstance(n_cns, int) or not 0 <= n_cns <= 239:
        raise ValueError(f"n_cns must be 0..239, not {n_cns!r}")
    if pres_latency_ns < 0 or hub_delay_ns < 0:
        raise ValueError(f"latencies must be >= 0 ns, not {pres_latency_ns!r}, {hub_delay_ns!r}")
    ifg_ns = IFG_BYTES * 8 * BIT_NS
    per_cn = (wire_time_ns(HDR + preq_payload) + wire_time_ns(HDR + pres_payload) +
              2 * hub_delay_ns + max(0, pres_latency_ns - ifg_ns))
    t = wire_time_ns(36) + n_cns * per_cn + wire_time_ns(23)
    slot = wire_time_ns(async_bytes) + 2 * hub_delay_ns if async_bytes else 0
    if async_response_ns:
        slot = max(slot, async_response_ns + CN_ASYNC_GUARD_NS)
    return (t + slot) / 1000
