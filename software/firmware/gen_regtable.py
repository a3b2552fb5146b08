"""csr.json -> regtable.h: the CSR table the firmware's `regs` command walks.

Generated from the SoC's own csr.json, so the table can never disagree with the gateware.
A run of registers named <stem>0, <stem>1, ... at consecutive addresses (the MN engine's
setpoints<i>_w<k> / feedback<i>_w<k>: 408 words with 8 slots) is one row with a count, its
names printed as stem + number: the table is in the 64 KiB ROM.
"""
import json
import re
import sys


def rows(regs):
    """[(stem or full name, addr, words, ro, count)] from the address-sorted registers."""
    out = []
    for name, r in regs:
        ro = int(r["type"] == "ro")
        m = re.fullmatch(r"(.*\D)(0|[1-9]\d*)", name)
        if m and out:
            stem, k = m.group(1), int(m.group(2))
            s, addr, words, pro, count = out[-1]
            if (s, words, pro) == (stem, r["size"], ro) and count and k == count and \
                    r["addr"] == addr + 4 * words * count:
                out[-1] = (s, addr, words, pro, count + 1)
                continue
        if m and m.group(2) == "0":
            out.append((m.group(1), r["addr"], r["size"], ro, 1))    # a run may start here
        else:
            out.append((name, r["addr"], r["size"], ro, 0))
    return out


def main(src, dst):
    with open(src) as f:
        doc = json.load(f)
    regs = sorted(doc["csr_registers"].items(), key=lambda kv: kv[1]["addr"])
    lines = ["/* Generated from csr.json by gen_regtable.py. Do not edit. */",
             "#include <stdint.h>",
             "/* count 0: name is the register's; count n: registers name0 .. name<n-1>, each",
             " * `words` 32-bit words, one after the other */",
             "struct regdesc { const char *name; uint32_t addr; uint8_t words; uint8_t ro; "
             "uint16_t count; };",
             "static const struct regdesc regtable[] = {"]
    table = rows(regs)
    for name, addr, words, ro, count in table:
        lines.append(f'\t{{"{name}", 0x{addr:08x}, {words}, {ro}, {count}}},')
    lines += ["};", f"#define REGTABLE_LEN {len(table)}", ""]
    with open(dst, "w") as f:
        f.write("\n".join(lines))


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: gen_regtable.py csr.json regtable.h")
    main(sys.argv[1], sys.argv[2])
