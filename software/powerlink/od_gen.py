"""od.py -> the firmware's C table, the XDD device description and the docs table.

    python3 od_gen.py c   <out>/od_table.h     (the firmware Makefile, every build)
    python3 od_gen.py xdd <out>/roboy_cn.xdd   (EPSG DS 311 XML, what openCONFIGURATOR imports)
    python3 od_gen.py md  <out>/objects.md

Standard library only (the firmware build runs the system python3).
"""
import os
import sys
from xml.sax.saxutils import quoteattr

try:
    from . import od
except ImportError:          # run as a script by the firmware Makefile
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import od

HEADER = "Generated from software/powerlink/od.py by od_gen.py. Do not edit."


def _runs(obj):
    """An object's sub-objects as table rows: an array's subs 1..n that differ only in their
    variable's element (motor[k], map[k]) are one row (count, stride), to keep the ROM table
    small; everything else is a row of its own."""
    rows, subs = [], list(obj.subs)
    while subs:
        s = subs.pop(0)
        run = [s]
        if obj.kind == "ARRAY" and s.sub and s.var and "[" in s.var:
            while subs and (subs[0].type, subs[0].access, subs[0].pdo) == (s.type, s.access,
                                                                           s.pdo) \
                    and subs[0].var == _element(s.var, len(run)):
                run.append(subs.pop(0))
        rows.append(run)
    return rows


def _element(var, k):
    """var with its first index moved on by k: motor[0].setpoint -> motor[k].setpoint."""
    base, rest = var.split("[", 1)
    i, tail = rest.split("]", 1)
    return f"{base}[{int(i) + k}]{tail}"


def c_table():
    """od_table.h: the rows od.c walks, the per-sub defaults of mapping arrays, and a
    compile-time check of each variable's C type against the object's data type (a mismatch
    is a build error)."""
    lines = [f"/* {HEADER} */", "#include <stdint.h>", ""]
    rows, checks, defs = [], [], []
    for obj, s in od.entries():
        ctype = od.TYPES[s.type][1]
        if s.var is not None:
            lv = f"od.{s.var}"
            checks.append(f"_Static_assert(_Generic({lv}, {ctype}: 1, default: 0), "
                          f"\"0x{obj.index:04X}/{s.sub}: {lv} is not {ctype}\");")
    for obj in sorted(od.OBJECTS, key=lambda o: o.index):
        for run in _runs(obj):
            s = run[0]
            size = od.TYPES[s.type][2]
            data = f"&od.{s.var}" if s.var is not None else "0"
            stride = f"sizeof(od.{s.var.split('[')[0]}[0])" if len(run) > 1 else "0"
            nodeid = s.default == od.NODEID
            values = [0 if x.default == od.NODEID else x.default for x in run]
            table = "0"
            if len(set(values)) > 1:
                table = f"od_defs_{obj.index:04x}_{s.sub}"
                defs.append(f"static const uint64_t {table}[{len(run)}] = {{" +
                            ", ".join(f"0x{v:x}ull" for v in values) + "};")
                values = [0]
            rows.append(f"\t{{0x{obj.index:04x}, {s.sub}, {len(run)}, OD_{s.type}, {size}, "
                        f"OD_{s.access.upper()}, OD_PDO_{s.pdo.upper()}, {int(nodeid)}, "
                        f"{stride}, {data}, 0x{values[0] & 0xFFFFFFFF:x}u, "
                        f"0x{values[0] >> 32:x}u, {table}}},  /* {s.name} */")
    # an array variable holds exactly the sub-objects that point into it
    bases = {}
    for obj, s in od.entries():
        if s.var is not None and "[" in s.var:
            base, k = s.var.split("[", 1)
            bases[base] = max(bases.get(base, 0), int(k.split("]", 1)[0]) + 1)
    for base, n in bases.items():
        checks.append(f"_Static_assert(sizeof(od.{base}) == {n} * sizeof(od.{base}[0]), "
                      f"\"od.{base} does not have {n} elements\");")
    lines += checks + [""] + defs + ["", f"#define OD_TABLE_LEN {len(rows)}",
                                     "static const struct od_entry od_table[OD_TABLE_LEN] = {"]
    lines += rows + ["};", ""]
    return "\n".join(lines)


def _default(s):
    if s.default == od.NODEID:
        return od.NODEID
    size = od.TYPES[s.type][2]
    return f"0x{s.default:0{2 * size}X}" if size >= 4 else str(s.default)


def _attrs(s):
    return (f'objectType="7" dataType="{od.TYPES[s.type][0]:04X}" accessType="{s.access}" '
            f'PDOmapping="{s.pdo}" defaultValue="{_default(s)}"')


def xdd():
    """The device description: ISO15745ProfileContainer with a device profile (identity) and
    a communication profile (data types, ObjectList, network management features)."""
    types = {"U8": "Unsigned8", "U16": "Unsigned16", "U32": "Unsigned32", "U64": "Unsigned64",
             "I16": "Integer16", "I32": "Integer32"}
    ref = ("      <ISO15745Reference>\n        <ISO15745Part>4</ISO15745Part>\n"
           "        <ISO15745Edition>1</ISO15745Edition>\n"
           "        <ProfileTechnology>Powerlink</ProfileTechnology>\n      </ISO15745Reference>")
    body = 'fileName="roboy_cn.xdd" fileCreator="od_gen.py" fileCreationDate="2026-12-21" ' \
           'fileVersion="01.00"'
    ident = {s.name: s.default for o in od.OBJECTS if o.index == 0x1018 for s in o.subs}
    out = ['<?xml version="1.0" encoding="UTF-8"?>', f"<!-- {HEADER} -->",
           '<ISO15745ProfileContainer xmlns="http://www.ethernet-powerlink.org" '
           'xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
           'xsi:schemaLocation="http://www.ethernet-powerlink.org Powerlink_Main.xsd">',
           "  <ISO15745Profile>", "    <ProfileHeader>",
           "      <ProfileIdentification>Powerlink_Device_Profile</ProfileIdentification>",
           "      <ProfileRevision>1</ProfileRevision>",
           "      <ProfileName>Roboy FPGA CN device profile</ProfileName>",
           "      <ProfileSource/>", "      <ProfileClassID>Device</ProfileClassID>", ref,
           "    </ProfileHeader>",
           f'    <ProfileBody xsi:type="ProfileBody_Device_Powerlink" {body}>',
           "      <DeviceIdentity>",
           "        <vendorName>Roboy SoC project (no EPSG vendor id)</vendorName>",
           f"        <vendorID>0x{ident['VendorId_U32']:08X}</vendorID>",
           "        <productName>Roboy FPGA CN (MyoControl motors)</productName>",
           f"        <productID>0x{ident['ProductCode_U32']:08X}</productID>",
           '        <version versionType="HW">1.00</version>',
           '        <version versionType="SW">1.00</version>',
           "      </DeviceIdentity>", "    </ProfileBody>", "  </ISO15745Profile>",
           "  <ISO15745Profile>", "    <ProfileHeader>",
           "      <ProfileIdentification>Powerlink_Communication_Profile"
           "</ProfileIdentification>",
           "      <ProfileRevision>1</ProfileRevision>",
           "      <ProfileName>Roboy FPGA CN communication profile</ProfileName>",
           "      <ProfileSource/>",
           "      <ProfileClassID>CommunicationNetwork</ProfileClassID>", ref,
           "    </ProfileHeader>",
           f'    <ProfileBody xsi:type="ProfileBody_CommunicationNetwork_Powerlink" {body}>',
           "      <ApplicationLayers>",
           f"        <identity><vendorID>0x{ident['VendorId_U32']:08X}</vendorID></identity>",
           "        <DataTypeList>"]
    for name, (code, _, _) in sorted(od.TYPES.items(), key=lambda kv: kv[1][0]):
        out.append(f'          <defType dataType="{code:04X}"><{types[name]}/></defType>')
    out += ["        </DataTypeList>", "        <ObjectList>"]
    for obj in sorted(od.OBJECTS, key=lambda o: o.index):
        name = quoteattr(obj.name)
        if obj.kind == "VAR":
            out.append(f'          <Object index="{obj.index:04X}" name={name} '
                       f'{_attrs(obj.subs[0])}/>')
            continue
        out.append(f'          <Object index="{obj.index:04X}" name={name} '
                   f'objectType="{obj.OBJECT_TYPE[obj.kind]}" subNumber="{len(obj.subs)}">')
        for s in obj.subs:
            out.append(f'            <SubObject subIndex="{s.sub:02X}" name={quoteattr(s.name)} '
                       f'{_attrs(s)}/>')
        out.append("          </Object>")
    out += ["        </ObjectList>", "      </ApplicationLayers>", "      <TransportLayers/>",
            "      <NetworkManagement>",
            '        <GeneralFeatures DLLFeatureMN="false" NMTBootTimeNotActive="5000000" '
            'NMTCycleTimeMin="2000" NMTCycleTimeMax="4294967295" NMTErrorEntries="0" '
            'SDOServer="true" SDOMaxConnections="1" SDOMaxParallelConnections="1" '
            f'PDORPDOChannels="1" PDORPDOChannelObjects="{od.RPDO_ENTRIES}" '
            f'PDOTPDOChannelObjects="{od.TPDO_ENTRIES}" PDOSelfReceipt="false"/>',
            '        <CNFeatures DLLCNFeatureMultiplex="false" DLLCNPResChaining="false" '
            'NMTCNSoC2PReq="0"/>',
            "        <Diagnostic/>", "      </NetworkManagement>", "    </ProfileBody>",
            "  </ISO15745Profile>", "</ISO15745ProfileContainer>", ""]
    return "\n".join(out)


def markdown():
    """The docs table: one row per object (an array's sub-objects 1..n as one row)."""
    out = [f"<!-- {HEADER} -->", "# CN object dictionary", "",
           "| index | sub | name | type | access | default | PDO |", "|---|---|---|---|---|---|---|"]
    for obj in sorted(od.OBJECTS, key=lambda o: o.index):
        subs = list(obj.subs)
        while subs:
            s = subs.pop(0)
            run = [s]
            while subs and (subs[0].type, subs[0].access, subs[0].pdo) == (s.type, s.access,
                                                                           s.pdo) \
                    and obj.kind == "ARRAY" and s.sub:
                run.append(subs.pop(0))
            sub = f"{run[0].sub}" if len(run) == 1 else f"{run[0].sub}..{run[-1].sub}"
            name = obj.name if obj.kind == "VAR" else f"{obj.name}.{s.name}"
            dflt = _default(s) if len(run) == 1 else "see od.py"
            out.append(f"| 0x{obj.index:04X} | {sub} | {name} | {s.type} | {s.access} | "
                       f"{dflt} | {s.pdo} |")
    return "\n".join(out) + "\n"


def main(argv):
    gens = {"c": c_table, "xdd": xdd, "md": markdown}
    if len(argv) != 3 or argv[1] not in gens:
        sys.exit("usage: od_gen.py c|xdd|md <output file>")
    os.makedirs(os.path.dirname(os.path.abspath(argv[2])), exist_ok=True)
    with open(argv[2], "w") as f:
        f.write(gens[argv[1]]())


if __name__ == "__main__":
    main(sys.argv)
