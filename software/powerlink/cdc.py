"""Concise device configuration (.cdc) writer: a readable YAML network description ->
the binary mnobd.cdc that openPOWERLINK's MN reads (and openCONFIGURATOR writes).

    python -m software.powerlink.cdc network.yaml -o mnobd.cdc [--dump] [--console]

Format (little-endian): u32 number of entries, then per entry u16 index, u8 subindex,
u32 size, size data bytes. The MN's file holds its own objects and, per CN, 0x1F22/<node> =
that CN's concise DCF in the same format; the MN writes a CN's DCF to it by SDO in file
order. The order here is the one openPOWERLINK's MN uses with openCONFIGURATOR's output
(docs/powerlink.md): mappings off, cycle, configuration date/time, thresholds, tolerance,
payload limits, mapping entries, mappings on.

YAML (numbers may be hex strings or ints):

    cycle_us: 5000
    conf_date: 15330            # 0x1020/1 of every CN, the MN's 0x1F26/<node>
    conf_time: 0                # 0x1020/2, the MN's 0x1F27/<node>
    nodes:
      1:
        pres_timeout_ns: 1000000          # MN 0x1F92/<node> (optional)
        loss_soc_threshold: 80            # CN 0x1C0B/3 (optional), loss_preq_threshold 0x1C0D/3
        loss_of_soc_tolerance_ns: 100000  # CN 0x1C14 (optional)
        rpdo: [{object: 0x6000/12, offset: 0}, {object: 0x6001/12}]   # offset: bytes;
        tpdo: default                     # omitted: packed after the previous entry

Each mapped object is checked against the CN's object dictionary (od.py: it must exist and be
mappable in that direction; its length is the object's); the payload limits written are the
mappings' sizes unless ``preq_limit`` / ``pres_limit`` are given.
"""
import argparse
import struct
import sys

import yaml

from . import od

# MN-side objects the writer sets (DS 301 names, sizes in bytes)
MN_OBJECTS = {0x1006: 4, 0x1F81: 4, 0x1F26: 4, 0x1F27: 4, 0x1F8B: 2, 0x1F8D: 2, 0x1F92: 4}
NODE_ASSIGNMENT_CN = 0x00000007   # node exists, is a CN, boot it (openPOWERLINK demo value)


class ConfigError(ValueError):
    pass


def _num(v, what):
    if isinstance(v, int) and not isinstance(v, bool):
        return v
    try:
        return int(str(v), 0)
    except ValueError:
        raise ConfigError(f"{what}: {v!r} is not a number") from None


def _cn_sub(index, sub):
    for obj, s in od.entries():
        if obj.index == index and s.sub == sub:
            return s
    raise ConfigError(f"0x{index:04X}/{sub}: no such object in the CN's dictionary (od.py)")


def _object(text, what):
    try:
        index, sub = str(text).split("/")
        return int(index, 16), int(sub, 0)
    except ValueError:
        raise ConfigError(f"{what}: object {text!r} is not <hex index>/<sub>") from None


def mapping(items, direction, where):
    """YAML list -> DS 301 mapping entries (u64); 'default' = the CN's default mapping."""
    if items == "default" or items is None:
        return list(od.DEFAULT_RPDO if direction == "RPDO" else od.DEFAULT_TPDO)
    if not isinstance(items, list):
        raise ConfigError(f"{where}: a list of {{object, offset}} or 'default', not {items!r}")
    entries, used, end = [], [], 0
    for k, it in enumerate(items):
        what = f"{where}[{k}]"
        if not isinstance(it, dict) or "object" not in it:
            raise ConfigError(f"{what}: needs 'object: <index>/<sub>', got {it!r}")
        index, sub = _object(it["object"], what)
        s = _cn_sub(index, sub)
        if s.pdo != direction:
            raise ConfigError(f"{what}: 0x{index:04X}/{sub} ({s.name}) is not "
                              f"{direction}-mappable")
        size = od.TYPES[s.type][2]
        off = _num(it.get("offset", end), f"{what}.offset")
        if off < 0 or off + size > od.ISOCHR_MAX_PAYLOAD:
            raise ConfigError(f"{what}: offset {off} outside the 1490-byte payload")
        for a, b, other in used:
            if off < b and a < off + size:
                raise ConfigError(f"{what}: bytes {off}..{off + size - 1} overlap {other}")
        used.append((off, off + size, it["object"]))
        end = off + size
        entries.append(od.mapping_entry(index, sub, 8 * off, 8 * size))
    if len(entries) > (od.RPDO_ENTRIES if direction == "RPDO" else od.TPDO_ENTRIES):
        raise ConfigError(f"{where}: {len(entries)} entries, the CN has "
                          f"{od.RPDO_ENTRIES if direction == 'RPDO' else od.TPDO_ENTRIES}")
    return entries


def _value(index, sub, v):
    """(index, sub, bytes) of a CN object, its size from od.py."""
    s = _cn_sub(index, sub)
    if s.access != "rw":
        raise ConfigError(f"0x{index:04X}/{sub} ({s.name}) is not writable")
    size = od.TYPES[s.type][2]
    if not 0 <= v < 1 << (8 * size):
        raise ConfigError(f"0x{index:04X}/{sub} ({s.name}): {v} does not fit {s.type}")
    return index, sub, v.to_bytes(size, "little")


def node_dcf(net, node_id, cfg):
    """The CN's concise DCF entries, (index, sub, data) in the order the MN writes them."""
    where = f"nodes.{node_id}"
    cfg = cfg or {}
    rpdo = mapping(cfg.get("rpdo", "default"), "RPDO", f"{where}.rpdo")
    tpdo = mapping(cfg.get("tpdo", "default"), "TPDO", f"{where}.tpdo")
    preq = _num(cfg.get("preq_limit", od.payload_bytes(rpdo)), f"{where}.preq_limit")
    pres = _num(cfg.get("pres_limit", od.payload_bytes(tpdo)), f"{where}.pres_limit")
    if od.payload_bytes(rpdo) > preq or od.payload_bytes(tpdo) > pres:
        raise ConfigError(f"{where}: a mapping is longer than its payload limit "
                          f"({od.payload_bytes(rpdo)}/{preq}, {od.payload_bytes(tpdo)}/{pres})")
    out = [_value(0x1600, 0, 0), _value(0x1A00, 0, 0),
           _value(0x1006, 0, _num(net["cycle_us"], "cycle_us")),
           _value(0x1020, 1, _num(net.get("conf_date", 0), "conf_date")),
           _value(0x1020, 2, _num(net.get("conf_time", 0), "conf_time"))]
    for key, index in (("loss_soc_threshold", 0x1C0B), ("loss_preq_threshold", 0x1C0D)):
        if key in cfg:
            out.append(_value(index, 3, _num(cfg[key], f"{where}.{key}")))
    if "loss_of_soc_tolerance_ns" in cfg:
        out.append(_value(0x1C14, 0, _num(cfg["loss_of_soc_tolerance_ns"],
                                          f"{where}.loss_of_soc_tolerance_ns")))
    out += [_value(0x1F98, 4, preq), _value(0x1F98, 5, pres)]
    out += [_value(0x1600, k + 1, e) for k, e in enumerate(rpdo)]
    out += [_value(0x1A00, k + 1, e) for k, e in enumerate(tpdo)]
    out += [_value(0x1600, 0, len(rpdo)), _value(0x1A00, 0, len(tpdo))]
    return out, preq, pres


def encode(entries):
    """entries [(index, sub, data)] -> concise DCF bytes."""
    out = [struct.pack("<I", len(entries))]
    for index, sub, data in entries:
        out.append(struct.pack("<HBI", index, sub, len(data)) + bytes(data))
    return b"".join(out)


def decode(blob):
    """Concise DCF bytes -> [(index, sub, data)]; refuses a truncated or overlong file."""
    if len(blob) < 4:
        raise ConfigError("concise DCF shorter than its 4-byte entry count")
    n, = struct.unpack_from("<I", blob)
    pos, out = 4, []
    for k in range(n):
        if pos + 7 > len(blob):
            raise ConfigError(f"entry {k}: header beyond the end ({len(blob)} bytes)")
        index, sub, size = struct.unpack_from("<HBI", blob, pos)
        pos += 7
        if pos + size > len(blob):
            raise ConfigError(f"entry {k} (0x{index:04X}/{sub}): {size} data bytes beyond the end")
        out.append((index, sub, blob[pos:pos + size]))
        pos += size
    if pos != len(blob):
        raise ConfigError(f"{len(blob) - pos} bytes after the last of {n} entries")
    return out


def network(net):
    """The MN's concise configuration: its own objects, then per CN its limits, expected
    configuration date/time, node assignment and 0x1F22/<node> (the CN's DCF)."""
    if not isinstance(net, dict) or "cycle_us" not in net or not net.get("nodes"):
        raise ConfigError("the network needs 'cycle_us' and 'nodes'")
    out = [(0x1006, 0, _num(net["cycle_us"], "cycle_us").to_bytes(4, "little"))]
    for node, cfg in sorted(net["nodes"].items(), key=lambda kv: _num(kv[0], "node id")):
        n = _num(node, "node id")
        if not 1 <= n <= 239:
            raise ConfigError(f"nodes: CN id {node!r} is not in 1..239")
        dcf, preq, pres = node_dcf(net, n, cfg)
        mn = [(0x1F81, NODE_ASSIGNMENT_CN), (0x1F26, _num(net.get("conf_date", 0), "conf_date")),
              (0x1F27, _num(net.get("conf_time", 0), "conf_time")), (0x1F8B, preq),
              (0x1F8D, pres)]
        if cfg and "pres_timeout_ns" in cfg:
            mn.append((0x1F92, _num(cfg["pres_timeout_ns"], f"nodes.{n}.pres_timeout_ns")))
        out += [(i, n, v.to_bytes(MN_OBJECTS[i], "little")) for i, v in mn]
        out.append((0x1F22, n, encode(dcf)))
    return encode(out)


def dump(blob, indent=""):
    lines = []
    for index, sub, data in decode(blob):
        if index == 0x1F22:
            lines.append(f"{indent}0x1F22/{sub}: concise DCF of CN {sub} ({len(data)} bytes)")
            lines += dump(data, indent + "  ")
        else:
            lines.append(f"{indent}0x{index:04X}/{sub} = 0x{int.from_bytes(data, 'little'):0{2 * len(data)}X}")
    return lines


def console_lines(blob, per_line=56):
    """The MN console commands that load blob (`pl cdc`, pl_cdc.c): the shell takes lines of
    up to 127 characters, so 56 bytes (112 hex digits) per `pl cdc hex`."""
    return (["pl cdc clear"] + [f"pl cdc hex {blob[i:i + per_line].hex()}"
                                for i in range(0, len(blob), per_line)] + ["pl cdc done"])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("network", help="YAML network description")
    ap.add_argument("-o", "--out", default="mnobd.cdc", help="concise DCF to write")
    ap.add_argument("--dump", action="store_true", help="print the entries written")
    ap.add_argument("--console", action="store_true",
                    help="print the MN console commands that load it (pl cdc ...)")
    args = ap.parse_args(argv)
    try:
        with open(args.network) as f:
            blob = network(yaml.safe_load(f))
    except (OSError, yaml.YAMLError, ConfigError) as e:
        sys.exit(f"error: {e}")
    with open(args.out, "wb") as f:
        f.write(blob)
    if args.dump:
        print("\n".join(dump(blob)))
    if args.console:
        print("\n".join(console_lines(blob)))
    print(f"{args.out}: {len(blob)} bytes")


if __name__ == "__main__":
    main()
