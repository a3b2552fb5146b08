"""Register documentation and C headers generated from the cores' RegisterMaps.

Addresses come from the build's csr.json (LiteX assigns them), field layouts and meanings from
the RegisterMap: neither is ever written by hand, so docs, firmware and gateware agree.
"""
import json
import os

__all__ = ["write_c_headers", "write_register_docs"]


def write_c_headers(regmaps, include_dir):
    """``<include_dir>/roboy/<core>_regs.h`` per core (enumerations, widths)."""
    d = os.path.join(include_dir, "roboy")
    os.makedirs(d, exist_ok=True)
    for name, regmap in regmaps.items():
        with open(os.path.join(d, f"{name}_regs.h"), "w") as f:
            f.write(regmap.c_header())


def write_register_docs(regmaps, out_dir):
    """``<out_dir>/docs/registers.md``: every project core's registers with addresses."""
    with open(os.path.join(out_dir, "csr.json")) as f:
        regs = json.load(f)["csr_registers"]
    addresses = {name: r["addr"] for name, r in regs.items()}
    docs = os.path.join(out_dir, "docs")
    os.makedirs(docs, exist_ok=True)
    text = ["# Registers of the project's cores", "",
            "Generated from the cores' RegisterMaps and this build's csr.json. LiteX's own "
            "cores (uart, timer0, ctrl, identifier) are listed in csr.csv.", ""]
    for name, regmap in regmaps.items():
        # A multi-word CSR is named once in csr.json; the map gives the start address.
        text.append(regmap.markdown(addresses=addresses))
    path = os.path.join(docs, "registers.md")
    with open(path, "w") as f:
        f.write("\n".join(text))
    return path
