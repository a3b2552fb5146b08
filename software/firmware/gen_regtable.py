"""csr.json -> regtable.h: the CSR table the firmware's `regs` command walks.

Generated from the SoC's own csr.json, so the table can never disagree with the gateware.
"""
import json
import sys


def main(src, dst):
    with open(src) as f:
        doc = json.load(f)
    regs = sorted(doc["csr_registers"].items(), key=lambda kv: kv[1]["addr"])
    lines = ["/* Generated from csr.json by gen_regtable.py. Do not edit. */",
             "#include <stdint.h>",
             "struct regdesc { const char *name; uint32_t addr; uint8_t words; uint8_t ro; };",
             "static const struct regdesc regtable[] = {"]
    for name, r in regs:
        lines.append(f'\t{{"{name}", 0x{r["addr"]:08x}, {r["size"]}, {int(r["type"] == "ro")}}},')
    lines += ["};", f"#define REGTABLE_LEN {len(regs)}", ""]
    with open(dst, "w") as f:
        f.write("\n".join(lines))


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: gen_regtable.py csr.json regtable.h")
    main(sys.argv[1], sys.argv[2])
