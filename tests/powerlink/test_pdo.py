"""PDO mapping in the multi-node sim (MN + 2 firmware CNs, its own namespace): the firmware's
own object listing agrees with the XDD of the same build; a CN configured by SDO writes in
the order openPOWERLINK's MN uses (mapping off, limits, entries, mapping on; the concise
DCF the .cdc writer makes from software/powerlink/network_example.yaml) stays
OPERATIONAL, applies a 36-byte PReq to exactly the mapped motors and sends the PRes its TPDO
mapping says; every bad write is refused with its DS 301 abort code and the CN keeps working.
Run in file order on one network (module fixture)."""
import re
import subprocess

import pytest
import yaml

from soc.base import REPO
from software.powerlink import cdc

from .conftest import BUILD, CYCLE_US, cn_line, kv, wait_for
from .test_od import xdd_default, xdd_objects

NETWORK = f"{REPO}/software/powerlink/network_example.yaml"


def entry(index, sub, off_bits, len_bits):
    """DS 301 mapping entry: length << 48 | offset << 32 | sub << 16 | index."""
    return len_bits << 48 | off_bits << 32 | sub << 16 | index


# CN 1's RPDO: 4 motors out of the MN's 7-motor PReq (motor m's setpoint at 5 (m - 1) bytes,
# mode after it), padded to 36 bytes (`pl preq 1 7 36`): motors 2, 5 and 7 where the MN put
# them, motor 12's setpoint from the bytes the MN filled for motor 1 and its mode from the
# pad byte (the mapping, not the layout, decides). Exactly the 36-byte PReqActPayloadLimit
# (tshark's dissector follows SDO-written mappings and flags a PReq of another size).
RPDO = [entry(0x6000, 12, 0, 32), entry(0x6001, 12, 280, 8),
        entry(0x6000, 2, 40, 32), entry(0x6001, 2, 72, 8),
        entry(0x6000, 5, 160, 32), entry(0x6001, 5, 192, 8),
        entry(0x6000, 7, 240, 32), entry(0x6001, 7, 272, 8)]
# CN 1's TPDO: motors 12, 5, 2 in the MN's motor 1, 2, 3 slots: 36 bytes
TPDO_MOTORS = (12, 5, 2)
TPDO = [entry(index, m, 96 * k + off, bits) for k, m in enumerate(TPDO_MOTORS)
        for index, off, bits in ((0x6100, 0, 32), (0x6101, 32, 16), (0x6102, 48, 16),
                                 (0x6103, 64, 16), (0x6104, 80, 16))]


def cn_dcf(node):
    """[(index, sub, data)] of CN node's concise DCF (0x1F22/node) in the example's .cdc."""
    with open(NETWORK) as f:
        mnobd = cdc.decode(cdc.network(yaml.safe_load(f)))
    return cdc.decode(next(d for i, s, d in mnobd if (i, s) == (0x1F22, node)))


def state_of(node):
    return re.search(r"^state: (\S+)", node.cmd("pl status"), re.M).group(1)


def sdo_write(mn, cn, index, sub, value, size):
    out = mn.cmd(f"pl sdo write {cn} {index:#x} {sub} {value:#x} {size}", 120)
    m = re.search(r"sdo: (ok|abort 0x[0-9a-f]+|timeout)", out)
    assert m, out
    return m.group(1)


def setpoints(cn):
    return {int(m): int(sp) for m, sp in
            re.findall(r"^motor (\d+): setpoint=(-?\d+) ", cn.cmd("pl motors"), re.M)}


def test_firmware_listing_matches_the_builds_xdd(plnet):
    """`pl od` lists the table the firmware runs (type, access, PDO, value); right after
    `pl node` every value is its default: all agree with the XDD this build generated."""
    mn, cn1, cn2 = plnet.nodes
    assert "NOT_ACTIVE" in cn1.cmd("pl node 1")
    assert "NOT_ACTIVE" in cn2.cmd("pl node 2")
    with open(f"{BUILD}/docs/roboy_cn.xdd") as f:
        _, objs = xdd_objects(f.read())
    lines = re.findall(r"^0x([0-9a-f]{4})/(\d+) (\w+) (\w+) (\w+) 0x([0-9a-f]{16})$",
                       cn1.cmd("pl od", 180), re.M)
    assert len(lines) == len(objs), (len(lines), len(objs))
    codes = {"U8": 0x5, "U16": 0x6, "U32": 0x7, "U64": 0x1B, "I16": 0x3, "I32": 0x4}
    for index, sub, typ, access, pdo, value in lines:
        key = (int(index, 16), int(sub))
        x = objs[key]
        assert (codes[typ], access, pdo) == (int(x["dataType"], 16), x["accessType"],
                                             x["PDOmapping"]), key
        if key != (0x1F8C, 0):                   # the NMT state itself
            d = xdd_default(x["defaultValue"])
            assert int(value, 16) == (1 if d == "$NODEID" else d), key


def test_boot(plnet):
    mn, cn1, cn2 = plnet.nodes
    assert "role: MN" in mn.cmd(f"pl mn {CYCLE_US} 1 2")
    for cn in (1, 2):
        wait_for(f"CN {cn} OPERATIONAL", lambda: cn_line(mn, cn).get("state") == "OPERATIONAL",
                 150)
    pdo = cn1.cmd("pl pdo")
    assert "rpdo: entries=24 objects=24 bytes=60 limit=60" in pdo, pdo
    assert "tpdo: entries=60 objects=60 bytes=144 limit=144" in pdo, pdo


def test_mapping_written_like_openpowerlink(plnet):
    mn, cn1, cn2 = plnet.nodes
    # the MN's side first (its .cdc would carry it: not done yet), so no PReq on the wire
    # disagrees with the mapping once it is on
    assert mn.cmd("pl preq 1 7 36") == ""
    # CN 1's concise DCF as the .cdc writer makes it from the example network, written in
    # its order (what a standard MN does with its mnobd.cdc)
    dcf = cn_dcf(1)
    assert [int.from_bytes(d, "little") for i, s, d in dcf if i == 0x1600 and s] == RPDO
    assert [int.from_bytes(d, "little") for i, s, d in dcf if i == 0x1A00 and s] == TPDO
    for index, sub, data in dcf:
        value = int.from_bytes(data, "little")
        assert sdo_write(mn, 1, index, sub, value, len(data)) == "ok", (hex(index), sub)
    assert f"value={RPDO[2]:#018x}" in mn.cmd("pl sdo read 1 0x1600 3", 120)
    pdo = cn1.cmd("pl pdo")
    assert "rpdo: entries=8 objects=8 bytes=36 limit=36" in pdo, pdo
    assert "tpdo: entries=15 objects=15 bytes=36 limit=36" in pdo, pdo
    assert "sdo: value=36 " in mn.cmd("pl sdo read 1 0x1F98 4", 120)
    assert state_of(cn1) == "OPERATIONAL"


def test_mapped_motors_get_the_setpoints(plnet):
    mn, cn1, cn2 = plnet.nodes
    before = setpoints(cn1)
    c0 = {**kv(cn1.cmd("pl status")), **kv(cn1.cmd("pl pdo"))}
    assert mn.cmd("pl set 1 0 3000") == ""                # motor m: 3000 + m - 1
    wait_for("CN 1 motor 2 at 3001", lambda: setpoints(cn1)[2] == 3001, 60)
    sp = setpoints(cn1)
    want = {**before, 12: 3000, 2: 3001, 5: 3004, 7: 3006}
    assert sp == want, (sp, want)
    c1 = {**kv(cn1.cmd("pl status")), **kv(cn1.cmd("pl pdo"))}
    assert c1["preq_undersized"] == c0["preq_undersized"] and c1["truncated"] == c0["truncated"]
    # the PRes is the TPDO mapping: CN motors 12, 5, 2 in the MN's motor 1..3 slots
    pres = wait_for("PRes with the mapped feedback", lambda: (lambda o: (
        "motor 1: position=3000 " in o and o))(mn.cmd("pl motors 1")), 60)
    assert "motor 2: position=3004 " in pres and "motor 3: position=3001 " in pres, pres
    assert cn_line(mn, 1)["state"] == "OPERATIONAL" and state_of(cn1) == "OPERATIONAL"


def test_preq_shorter_than_the_mapping_is_counted(plnet):
    """20 bytes (`pl preq 1 4`) against a 36-byte mapping: an error (preq_undersized), the
    entries inside it (motors 12 and 2) applied, motors 5 and 7 keep their values."""
    mn, cn1, cn2 = plnet.nodes
    c0 = {**kv(cn1.cmd("pl status")), **kv(cn1.cmd("pl pdo"))}
    assert mn.cmd("pl preq 1 4") == "" and mn.cmd("pl set 1 0 4000") == ""
    wait_for("CN 1 motor 2 at 4001", lambda: setpoints(cn1)[2] == 4001, 60)
    sp = setpoints(cn1)
    assert (sp[12], sp[2], sp[5], sp[7]) == (4000, 4001, 3004, 3006), sp
    c1 = {**kv(cn1.cmd("pl status")), **kv(cn1.cmd("pl pdo"))}
    assert int(c1["preq_undersized"]) > int(c0["preq_undersized"])
    assert int(c1["preq_short"]) > int(c0["preq_short"])
    assert mn.cmd("pl preq 1 7 36") == ""


@pytest.mark.parametrize("index, sub, value, size, abort", [
    (0x1600, 1, entry(0x6000, 1, 0, 32), 8, "0x06040043"),   # entry while sub 0 != 0
    (0x1400, 2, 1, 1, "0x06040043"),                         # comm. param while it is on
    (0x1600, 0, 0, 1, None),                                 # mapping off: entries writable
    (0x1600, 1, entry(0x2000, 1, 0, 8), 8, "0x06020000"),    # no such object
    (0x1600, 1, entry(0x6100, 1, 0, 32), 8, "0x06040041"),   # feedback: TPDO only
    (0x1600, 1, entry(0x1006, 0, 0, 32), 8, "0x06040041"),   # not mappable at all
    (0x1600, 1, entry(0x6000, 1, 0, 16), 8, "0x08000000"),   # length != the object's
    (0x1600, 1, 0x00016000, 4, "0x06070010"),                # an entry is 8 bytes
    (0x1600, 25, entry(0x6000, 1, 480, 32), 8, None),        # ends at byte 64 ...
    (0x1600, 0, 25, 1, "0x06040042"),                        # ... beyond the 60-byte limit
    (0x1600, 0, 65, 1, "0x06090031"),                        # more entries than it has
    (0x1F98, 4, 1491, 2, "0x06090031"),                      # above IsochrRxMaxPayload
    (0x1600, 25, 0, 8, None),
    (0x1600, 0, 24, 1, None),                                # the default mapping again
    (0x1F98, 5, 100, 2, "0x06040042"),                       # below the 144-byte TPDO
])
def test_bad_writes_abort(plnet, index, sub, value, size, abort):
    mn, cn1, cn2 = plnet.nodes
    got = sdo_write(mn, 2, index, sub, value, size)
    assert got == (f"abort {abort}" if abort else "ok"), got


def test_cn_after_refusals(plnet):
    mn, cn1, cn2 = plnet.nodes
    log = cn2.cmd("pl log")
    assert "pdo: 0x1600: mapping ends beyond the 60-byte limit (abort 0x06040042)" in log, log
    assert "pdo: 0x6100/1 is not RPDO-mappable" in log, log
    assert "last refusal: 0x1F98/5 = 100: below the TPDO's 144 bytes" in cn2.cmd("pl pdo")
    assert state_of(cn2) == "OPERATIONAL" and cn_line(mn, 2)["state"] == "OPERATIONAL"
    assert mn.cmd("pl set 2 0 500") == ""
    wait_for("CN 2 with the default mapping again", lambda: setpoints(cn2) == {
        m: 499 + m for m in range(1, 13)}, 60)


def test_capture_clean(plnet):
    """tshark reads every frame (36-byte PReq/PRes, 8-byte SDO writes) with no malformed
    or warning entry, apart from the 20-byte PReqs sent on purpose against CN 1's 36-byte
    mapping (the dissector decodes PDOs by the mappings the SDO writes set up)."""
    plnet.stop_capture()
    r = subprocess.run(["tshark", "-r", plnet.capture_path, "-Y",
                        "epl && !(epl.mtyp == 3 && epl.preq.size == 20) && "
                        "(_ws.malformed || _ws.expert.severity >= warning)"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout == "", r.stdout + r.stderr
    r = subprocess.run(["tshark", "-r", plnet.capture_path, "-Y", "epl.mtyp == 4 && "
                        "epl.src == 1 && epl.pres.size == 36", "-T", "fields", "-e",
                        "frame.number"], capture_output=True, text=True, timeout=300)
    assert r.stdout.split(), "no 36-byte PRes of CN 1 on the wire"
