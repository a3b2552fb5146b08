"""The CN's object dictionary (EPSG DS 301): the one definition of every object.

The firmware's C table (od_table.h), the XDD device description that openCONFIGURATOR
imports and the docs table are all generated from OBJECTS (od_gen.py, run by the firmware's
Makefile), so the three can never disagree. Standard library only: the firmware build runs it
with the plain python3.

Each sub-object names the C lvalue inside ``struct od_vars`` (od.h) that holds it; the
generated table checks that lvalue's C type at compile time, so a wrong type here is a build
error, not a wrong byte on the wire. ``var=None`` is a constant: reads answer the default.
"""
from dataclasses import dataclass

NODEID = "$NODEID"     # default = the node's own id (XDD: "$NODEID", as openCONFIGURATOR writes)

# name: (DS 301 data type code, C type, bytes)
TYPES = {
    "U8": (0x0005, "uint8_t", 1), "U16": (0x0006, "uint16_t", 2),
    "U32": (0x0007, "uint32_t", 4), "U64": (0x001B, "uint64_t", 8),
    "I16": (0x0003, "int16_t", 2), "I32": (0x0004, "int32_t", 4),
}
ACCESS = ("const", "ro", "rw")
PDO = ("no", "RPDO", "TPDO")       # RPDO: may be mapped into the PReq, TPDO: into the PRes

MOTORS = 12                        # pl_defs.h PL_MOTORS (checked by tests/powerlink/test_od.py)
RPDO_ENTRIES = 64                  # capacity of 0x1600 / 0x1A00 (DS 301 allows up to 254)
TPDO_ENTRIES = 64
# Payload limits: what the firmware CN takes and sends (DS 301's frame maximum).
ISOCHR_MAX_PAYLOAD = 1490


@dataclass(frozen=True)
class Sub:
    sub: int
    name: str
    type: str
    access: str
    default: object = 0            # int or NODEID
    var: object = None             # C lvalue in struct od_vars, None = constant
    pdo: str = "no"

    def __post_init__(self):
        if self.type not in TYPES or self.access not in ACCESS or self.pdo not in PDO:
            raise ValueError(f"sub {self.sub} {self.name}: bad type/access/pdo "
                             f"{self.type!r}/{self.access!r}/{self.pdo!r}")
        if self.var is None and self.access == "rw":
            raise ValueError(f"{self.name}: a writable object needs a variable")


@dataclass(frozen=True)
class Object:
    index: int
    name: str
    kind: str                      # VAR, ARRAY, RECORD
    subs: tuple

    OBJECT_TYPE = {"VAR": 7, "ARRAY": 8, "RECORD": 9}


def var(index, name, type, access, default=0, c=None, pdo="no"):
    return Object(index, name, "VAR", (Sub(0, name, type, access, default, c, pdo),))


def record(index, name, subs, kind="RECORD", count_access="const", count_var=None,
           count_default=None):
    """sub 0 (NumberOfEntries, U8) first: the highest sub-index unless given."""
    n = max(s.sub for s in subs)
    sub0 = Sub(0, "NumberOfEntries", "U8", count_access,
               n if count_default is None else count_default, count_var)
    return Object(index, name, kind, (sub0,) + tuple(subs))


def mapping_entry(index, sub, offset_bits, length_bits):
    """DS 301 mapping entry (u64): length << 48 | offset << 32 | subindex << 16 | index."""
    return length_bits << 48 | offset_bits << 32 | sub << 16 | index


# The default mapping = the layout the project's MN always used (docs/powerlink.md): PReq
# motor m (1-based) at 5 (m - 1): setpoint i32, mode u8; PRes motor m at 12 (m - 1): position
# i32, velocity, displacement, current i16, status u16.
PREQ_FIELDS = ((0x6000, 32), (0x6001, 8))
PRES_FIELDS = ((0x6100, 32), (0x6101, 16), (0x6102, 16), (0x6103, 16), (0x6104, 16))


def default_mapping(fields):
    entries, off = [], 0
    for m in range(1, MOTORS + 1):
        for index, bits in fields:
            entries.append(mapping_entry(index, m, off, bits))
            off += bits
    return entries


def payload_bytes(mapping):
    """PDO payload size of a mapping: the end of its last-ending entry, in bytes."""
    return max(((e >> 32 & 0xFFFF) + (e >> 48) for e in mapping if e), default=0) // 8


DEFAULT_RPDO = default_mapping(PREQ_FIELDS)
DEFAULT_TPDO = default_mapping(PRES_FIELDS)


def _pdo_comm(index, name, c):
    return record(index, name, (
        Sub(1, "NodeID_U8", "U8", "rw", 0, f"{c}.node_id"),
        Sub(2, "MappingVersion_U8", "U8", "rw", 0, f"{c}.version")))


def _pdo_map(index, name, c, capacity, default):
    subs = tuple(Sub(k, "ObjectMapping", "U64", "rw", default[k - 1] if k <= len(default) else 0,
                     f"{c}.map[{k - 1}]") for k in range(1, capacity + 1))
    return record(index, name, subs, kind="ARRAY", count_access="rw",
                  count_var=f"{c}.count", count_default=len(default))


def _threshold(index, name, c):
    # DS 301 threshold counter: CumulativeCnt counts every event, ThresholdCnt +8 per event
    # and -1 per cycle without it; Threshold 0 = monitoring off (the default here, see
    # docs/powerlink.md: a slow simulation would trip DS 301's 15 on every console command).
    return record(index, name, (
        Sub(1, "CumulativeCnt_U32", "U32", "rw", 0, f"{c}.cumulative"),
        Sub(2, "ThresholdCnt_U32", "U32", "ro", 0, f"{c}.count"),
        Sub(3, "Threshold_U32", "U32", "rw", 0, f"{c}.threshold")))


def _motor_array(index, name, type, access, field, pdo):
    subs = tuple(Sub(m, f"Motor{m}", type, access, 0, f"motor[{m - 1}].{field}", pdo)
                 for m in range(1, MOTORS + 1))
    return record(index, name, subs, kind="ARRAY")


OBJECTS = (
    var(0x1000, "NMT_DeviceType_U32", "U32", "const", 0x000F0191, "device_type"),
    var(0x1001, "ERR_ErrorRegister_U8", "U8", "ro", 0, "error_register"),
    var(0x1006, "NMT_CycleLen_U32", "U32", "rw", 0, "cycle_len_us"),
    record(0x1018, "NMT_IdentityObject_REC", (
        Sub(1, "VendorId_U32", "U32", "const", 0, "vendor_id"),       # no EPSG id assigned
        Sub(2, "ProductCode_U32", "U32", "const", 0x52420001, "product_code"),   # "RB" 1
        Sub(3, "RevisionNo_U32", "U32", "const", 0x00010000, "revision"),
        Sub(4, "SerialNo_U32", "U32", "const", NODEID, "serial"))),
    record(0x1020, "CFM_VerifyConfiguration_REC", (
        Sub(1, "ConfDate_U32", "U32", "rw", 0, "conf_date"),     # days since 1984-01-01
        Sub(2, "ConfTime_U32", "U32", "rw", 0, "conf_time"))),   # ms after midnight
    _pdo_comm(0x1400, "PDO_RxCommParam_00h_REC", "rpdo_comm"),
    _pdo_map(0x1600, "PDO_RxMappParam_00h_AU64", "rpdo", RPDO_ENTRIES, DEFAULT_RPDO),
    _pdo_comm(0x1800, "PDO_TxCommParam_00h_REC", "tpdo_comm"),
    _pdo_map(0x1A00, "PDO_TxMappParam_00h_AU64", "tpdo", TPDO_ENTRIES, DEFAULT_TPDO),
    _threshold(0x1C0B, "DLL_CNLossSoC_REC", "loss_soc"),
    _threshold(0x1C0D, "DLL_CNLossPReq_REC", "loss_preq"),
    _threshold(0x1C0F, "DLL_CNCRCError_REC", "crc_error"),
    # 0 = the CN's own rule: 8 cycles of 0x1006 without a SoC (docs/powerlink.md)
    var(0x1C14, "DLL_CNLossOfSocTolerance_U32", "U32", "rw", 0, "loss_of_soc_tolerance_ns"),
    # isochronous, SDO by ASnd, NMT info services
    var(0x1F82, "NMT_FeatureFlags_U32", "U32", "const", 0x00000045, "feature_flags"),
    var(0x1F83, "NMT_EPLVersion_U8", "U8", "const", 0x20),
    var(0x1F8C, "NMT_CurrNMTState_U8", "U8", "ro", 0, "nmt_state"),
    record(0x1F93, "NMT_EPLNodeID_REC", (
        Sub(1, "NodeID_U8", "U8", "ro", NODEID, "node_id"),)),
    record(0x1F98, "NMT_CycleTiming_REC", (
        Sub(1, "IsochrTxMaxPayload_U16", "U16", "const", ISOCHR_MAX_PAYLOAD),
        Sub(2, "IsochrRxMaxPayload_U16", "U16", "const", ISOCHR_MAX_PAYLOAD),
        Sub(3, "PResMaxLatency_U32", "U32", "const", 1000000),    # ns: a firmware PRes
        # defaults = the default mapping's sizes (60 / 144 bytes), so the project's MN,
        # which writes neither, keeps working
        Sub(4, "PReqActPayloadLimit_U16", "U16", "rw", payload_bytes(DEFAULT_RPDO),
            "preq_limit"),
        Sub(5, "PResActPayloadLimit_U16", "U16", "rw", payload_bytes(DEFAULT_TPDO),
            "pres_limit"),
        Sub(6, "ASndMaxLatency_U32", "U32", "const", 1000000),    # ns: a polled firmware
        Sub(7, "MultiplCycleCnt_U8", "U8", "rw", 0, "multipl_cycle_cnt"),
        Sub(8, "AsyncMTU_U16", "U16", "rw", 300, "async_mtu"))),
    var(0x1F99, "NMT_CNBasicEthernetTimeout_U32", "U32", "rw", 5000000, "basic_eth_timeout_us"),
    _motor_array(0x6000, "Motor_Setpoint_AI32", "I32", "rw", "setpoint", "RPDO"),
    # 0 position, 1 velocity, 2 displacement, 3 pwm (any other value disables the motor)
    _motor_array(0x6001, "Motor_Mode_AU8", "U8", "rw", "mode", "RPDO"),
    _motor_array(0x6100, "Motor_Position_AI32", "I32", "ro", "position", "TPDO"),
    _motor_array(0x6101, "Motor_Velocity_AI16", "I16", "ro", "velocity", "TPDO"),
    _motor_array(0x6102, "Motor_Displacement_AI16", "I16", "ro", "displacement", "TPDO"),
    _motor_array(0x6103, "Motor_Current_AI16", "I16", "ro", "current", "TPDO"),
    # bit 0 enabled, 1 board absent, 2 watchdog safe state, 3 saturated, 4..5 mode
    _motor_array(0x6104, "Motor_Status_AU16", "U16", "ro", "status", "TPDO"),
)


def entries():
    """(Object, Sub) of every sub-object, in index / sub-index order."""
    for obj in sorted(OBJECTS, key=lambda o: o.index):
        for s in obj.subs:
            yield obj, s
