"""The .cdc writer (software/powerlink/cdc.py): the binary layout openPOWERLINK's MN reads
(u32 count; per entry u16 index, u8 subindex, u32 size, data), the MN's objects plus one
nested concise DCF per CN (0x1F22/<node>) in the order a standard MN writes it, mappings
checked against the CN's object dictionary, bad descriptions refused naming the item."""
import struct
import subprocess
import sys

import pytest
import yaml

from software.powerlink import cdc, od
from soc.base import REPO

EXAMPLE = f"{REPO}/software/powerlink/network_example.yaml"


def example():
    with open(EXAMPLE) as f:
        return yaml.safe_load(f)


def test_binary_layout():
    blob = cdc.encode([(0x1006, 0, b"\x88\x13\x00\x00"), (0x1F22, 1, b"\x00\x00\x00\x00")])
    assert blob == (b"\x02\x00\x00\x00" + b"\x06\x10\x00\x04\x00\x00\x00\x88\x13\x00\x00" +
                    b"\x22\x1f\x01\x04\x00\x00\x00\x00\x00\x00\x00")
    assert cdc.decode(blob) == [(0x1006, 0, b"\x88\x13\x00\x00"), (0x1F22, 1, bytes(4))]
    for bad in (blob[:3], blob[:-1], blob + b"\0"):
        with pytest.raises(cdc.ConfigError):
            cdc.decode(bad)


def test_example_network():
    mnobd = cdc.decode(cdc.network(example()))
    mn = {(i, s): d for i, s, d in mnobd}
    assert mnobd[0] == (0x1006, 0, struct.pack("<I", 5000))
    assert mn[0x1F81, 1] == mn[0x1F81, 2] == struct.pack("<I", 7)
    assert mn[0x1F8B, 1] == mn[0x1F8D, 1] == struct.pack("<H", 36)       # from the mapping
    assert mn[0x1F8B, 2] == struct.pack("<H", 60) and mn[0x1F8D, 2] == struct.pack("<H", 144)
    assert mn[0x1F26, 1] == struct.pack("<I", 15330)
    dcf = cdc.decode(mn[0x1F22, 1])
    keys = [(i, s) for i, s, _ in dcf]
    # mappings off first, on last; limits before the entries
    assert keys[:5] == [(0x1600, 0), (0x1A00, 0), (0x1006, 0), (0x1020, 1), (0x1020, 2)]
    assert keys[-2:] == [(0x1600, 0), (0x1A00, 0)]
    assert keys.index((0x1F98, 4)) < keys.index((0x1600, 1))
    assert dcf[-2][2] == b"\x08" and dcf[-1][2] == b"\x0f"
    # every value has its object's size, every object is writable in the CN's dictionary
    subs = {(o.index, s.sub): s for o, s in od.entries()}
    for index, sub, data in dcf:
        s = subs[index, sub]
        assert s.access == "rw" and len(data) == od.TYPES[s.type][2], (hex(index), sub)
    rpdo = [int.from_bytes(d, "little") for i, s, d in dcf if i == 0x1600 and s]
    assert rpdo[0] == od.mapping_entry(0x6000, 12, 0, 32)
    assert rpdo[1] == od.mapping_entry(0x6001, 12, 280, 8)
    assert od.payload_bytes(rpdo) == 36
    # CN 2: the default mapping, i.e. the fixed layout
    dcf2 = cdc.decode(mn[0x1F22, 2])
    assert [int.from_bytes(d, "little") for i, s, d in dcf2 if i == 0x1A00 and s] == \
        od.DEFAULT_TPDO


@pytest.mark.parametrize("patch, message", [
    ({"rpdo": [{"object": "0x6100/1"}]}, "is not RPDO-mappable"),
    ({"rpdo": [{"object": "0x6000/13"}]}, "no such object"),
    ({"rpdo": [{"object": "0x6000/1"}, {"object": "0x6001/1", "offset": 2}]}, "overlap"),
    ({"rpdo": [{"object": "0x6000/1", "offset": 1488}]}, "outside the 1490-byte payload"),
    ({"rpdo": [{"object": "6000"}]}, "is not <hex index>/<sub>"),
    ({"preq_limit": 10, "rpdo": "default"}, "longer than its payload limit"),
    ({"loss_soc_threshold": -1}, "does not fit U32"),
])
def test_bad_descriptions_refused(patch, message):
    net = {"cycle_us": 5000, "nodes": {3: patch}}
    with pytest.raises(cdc.ConfigError, match=message):
        cdc.network(net)
    with pytest.raises(cdc.ConfigError, match="not in 1..239"):
        cdc.network({"cycle_us": 5000, "nodes": {240: {}}})


def test_cli(tmp_path):
    out = tmp_path / "mnobd.cdc"
    r = subprocess.run([sys.executable, "-m", "software.powerlink.cdc", EXAMPLE, "-o", str(out),
                        "--dump"], cwd=REPO, capture_output=True, text=True, check=True)
    assert "0x1F22/1: concise DCF of CN 1" in r.stdout and "  0x1600/0 = 0x08" in r.stdout
    assert out.read_bytes() == cdc.network(example())
    bad = tmp_path / "bad.yaml"
    bad.write_text("cycle_us: 5000\nnodes: {1: {tpdo: [{object: 0x6000/1}]}}\n")
    r = subprocess.run([sys.executable, "-m", "software.powerlink.cdc", str(bad), "-o",
                        str(tmp_path / "x.cdc")], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 1 and r.stderr.startswith("error: nodes.1.tpdo[0]: 0x6000/1"), r.stderr
