"""The object dictionary's one definition (software/powerlink/od.py): the firmware's C table
and the XDD generated from it agree object by object (type, access, default, PDO mapping);
the default mapping is the fixed layout the project's MN and the gateware use. No sim, no
root: the generator runs as the firmware Makefile runs it."""
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from cores.powerlink import frames
from software.powerlink import od

REPO = Path(__file__).resolve().parents[2]
GEN = REPO / "software" / "powerlink" / "od_gen.py"
NS = {"x": "http://www.ethernet-powerlink.org"}
XSI = "{http://www.w3.org/2001/XMLSchema-instance}type"
ROW = re.compile(r'^\t\{0x([0-9a-f]{4}), (\d+), (\d+), OD_(\w+), (\d), OD_(\w+), OD_PDO_(\w+), '
                 r'([01]), (0|sizeof\(od\.[\w.]+\[0\]\)), (0|&od\.\S+), 0x([0-9a-f]+)u, '
                 r'0x([0-9a-f]+)u, (0|od_defs_\w+)\},  /\* (\w+) \*/$', re.M)
DEFS = re.compile(r"^static const uint64_t (od_defs_\w+)\[(\d+)\] = \{(.*)\};$", re.M)


def generate(kind, out):
    # the system python3 with no package path, exactly as the Makefile runs it
    subprocess.run(["python3", str(GEN), kind, str(out)], check=True, cwd="/")
    return out.read_text()


def c_rows(text):
    """{(index, sub): fields} of every sub-object in the generated table (a row may stand
    for a run of an array's sub-objects, with one default each from an od_defs array)."""
    defs = {name: [int(v.strip().rstrip("ul"), 16) for v in body.split(",")]
            for name, n, body in DEFS.findall(text)}
    rows = {}
    for m in ROW.finditer(text):
        index, sub, count, typ, size, access, pdo, nodeid, stride, data, lo, hi, table, name = \
            m.groups()
        count = int(count)
        assert (count > 1) == (stride != "0"), m.group(0)
        values = defs[table] if table != "0" else [int(hi, 16) << 32 | int(lo, 16)] * count
        assert len(values) == count, m.group(0)
        for k in range(count):
            rows[int(index, 16), int(sub) + k] = dict(
                type=typ, size=int(size), access=access.lower(), pdo=pdo,
                name=name if count == 1 else None,
                default="$NODEID" if nodeid == "1" else values[k], const=data == "0")
    return rows


def xdd_objects(text):
    """{(index, sub): attributes} of the communication profile's ObjectList."""
    root = ET.fromstring(text)
    bodies = [b for b in root.iterfind(".//x:ProfileBody", NS)
              if b.get(XSI) == "ProfileBody_CommunicationNetwork_Powerlink"]
    assert len(bodies) == 1
    objs = {}
    for o in bodies[0].iterfind("x:ApplicationLayers/x:ObjectList/x:Object", NS):
        index = int(o.get("index"), 16)
        subs = o.findall("x:SubObject", NS)
        if not subs:
            assert o.get("objectType") == "7"
            objs[index, 0] = o.attrib
        else:
            assert o.get("objectType") in ("8", "9") and int(o.get("subNumber")) == len(subs)
            for s in subs:
                objs[index, int(s.get("subIndex"), 16)] = s.attrib
    return root, objs


def xdd_default(v):
    return v if v == "$NODEID" else int(v, 0)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    d = tmp_path_factory.mktemp("od")
    return generate("c", d / "od_table.h"), generate("xdd", d / "roboy_cn.xdd"), \
        generate("md", d / "objects.md")


def test_every_c_entry_is_in_the_xdd_with_the_same_type_access_default(generated):
    c_text, xdd_text, _ = generated
    rows = c_rows(c_text)
    n = int(re.search(r"#define OD_TABLE_LEN (\d+)", c_text).group(1))
    found = ROW.findall(c_text)
    assert len(found) == n, "a table row was not parsed"
    keys = [(int(r[0], 16), int(r[1])) for r in found]
    assert keys == sorted(keys), "od_find's binary search needs rows in index/sub order"
    assert len(rows) == sum(len(o.subs) for o in od.OBJECTS)
    _, objs = xdd_objects(xdd_text)
    assert set(objs) == set(rows), set(objs) ^ set(rows)
    for key, r in rows.items():
        x = objs[key]
        where = f"0x{key[0]:04X}/{key[1]}"
        assert int(x["dataType"], 16) == od.TYPES[r["type"]][0], where
        assert od.TYPES[r["type"]][2] == r["size"], where
        assert x["accessType"] == r["access"], where
        assert xdd_default(x["defaultValue"]) == r["default"], where
        assert x["PDOmapping"] == r["pdo"].replace("NO", "no"), where
        assert r["name"] is None or x["name"] == r["name"], where
        assert r["access"] != "rw" or not r["const"], f"{where}: writable but no variable"


def test_xdd_identity_and_features(generated):
    root, objs = xdd_objects(generated[1])
    ident = root.find(".//x:DeviceIdentity", NS)
    assert int(ident.find("x:productID", NS).text, 16) == int(objs[0x1018, 2]["defaultValue"], 0)
    gf = root.find(".//x:NetworkManagement/x:GeneralFeatures", NS).attrib
    assert gf["DLLFeatureMN"] == "false"
    assert int(gf["PDORPDOChannelObjects"]) == od.RPDO_ENTRIES
    assert int(gf["PDOTPDOChannelObjects"]) == od.TPDO_ENTRIES
    assert max(s for i, s in objs if i == 0x1600) == od.RPDO_ENTRIES
    assert max(s for i, s in objs if i == 0x1A00) == od.TPDO_ENTRIES


def test_constants_match_the_firmware_and_gateware(generated):
    defs = (REPO / "software" / "firmware" / "pl_defs.h").read_text()
    odh = (REPO / "software" / "firmware" / "od.h").read_text()
    assert int(re.search(r"#define PL_MOTORS (\d+)", defs).group(1)) == od.MOTORS == frames.MOTORS
    entries = int(re.search(r"#define OD_PDO_ENTRIES (\d+)", odh).group(1))
    assert entries == od.RPDO_ENTRIES == od.TPDO_ENTRIES
    # the default mapping is the fixed layout: PReq 60, PRes 144 bytes, no gaps, no overlap
    assert od.payload_bytes(od.DEFAULT_RPDO) == frames.PREQ_PAYLOAD
    assert od.payload_bytes(od.DEFAULT_TPDO) == frames.PRES_PAYLOAD
    for mapping, size in ((od.DEFAULT_RPDO, frames.PREQ_PAYLOAD),
                          (od.DEFAULT_TPDO, frames.PRES_PAYLOAD)):
        bits = sorted((e >> 32 & 0xFFFF, e >> 48) for e in mapping)
        assert sum(n for _, n in bits) == 8 * size
        assert all(a + n == b for (a, n), (b, _) in zip(bits, bits[1:]))
    rows = c_rows(generated[0])
    assert rows[0x1F98, 4]["default"] == frames.PREQ_PAYLOAD
    assert rows[0x1F98, 5]["default"] == frames.PRES_PAYLOAD
    # motor 1's setpoint first in the PReq, motor 1's position first in the PRes
    assert rows[0x1600, 1]["default"] == 0x0020000000016000
    assert rows[0x1A00, 1]["default"] == 0x0020000000016100


def test_docs_table_lists_every_object(generated):
    md = generated[2]
    for o in od.OBJECTS:
        assert f"| 0x{o.index:04X} |" in md, hex(o.index)


def test_bad_definition_refused():
    with pytest.raises(ValueError, match="bad type"):
        od.Sub(1, "x", "U7", "rw", 0, "x")
    with pytest.raises(ValueError, match="needs a variable"):
        od.Sub(1, "x", "U8", "rw", 0, None)


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))
