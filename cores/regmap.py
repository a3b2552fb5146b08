"""One register description per core, from which everything else is generated.

A :class:`RegisterMap` lists the CPU-visible registers of a core.  From it come:

* the Amaranth side: :meth:`RegisterMap.signature` is the ``csr`` member of the core's
  ``wiring.Component`` signature, one port per register, packed with
  ``amaranth.lib.data.StructLayout`` (fields from bit 0 up);
* the LiteX side (``soc/amaranth_core.py``): one ``CSRStorage`` / ``CSRStatus`` per register
  with the same ``CSRField`` packing (also from bit 0 up), so the ports line up bit for bit;
* the C side: LiteX's ``csr.h`` (addresses, field offsets/sizes) plus :meth:`c_header`
  (enumerated field values and register counts);
* the docs: :meth:`markdown`.

Directions are named from the CPU's point of view:

* ``rw``: CPU writes, core reads (a setpoint, a gain).  ``strobe=True`` adds an input
  ``<name>_stb`` to the core that pulses for one cycle on each CPU write (commands, FIFO pops).
* ``ro``: core drives, CPU reads (a status, a measurement).
"""
from dataclasses import dataclass, field as dc_field, replace
import re

from amaranth.hdl import unsigned
from amaranth.lib import data, wiring
from amaranth.lib.wiring import In, Out

__all__ = ["Field", "Reg", "RegisterMap"]

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
CSR_WIDTH = 32  # LiteX csr_data_width of this SoC: a register wider than this spans words


def _check_name(kind, name):
    if not isinstance(name, str) or not _NAME.match(name) or "__" in name:
        raise ValueError(f"{kind} name {name!r} must be lower_snake_case without '__'")


@dataclass(frozen=True)
class Field:
    """A bit field of a register.  ``values`` maps names to enumerated values (docs + C)."""
    name: str
    width: int
    desc: str = ""
    reset: int = 0
    values: dict = dc_field(default_factory=dict)

    def __post_init__(self):
        _check_name("field", self.name)
        if not isinstance(self.width, int) or not 1 <= self.width <= 64:
            raise ValueError(f"field {self.name!r}: width {self.width!r} not in 1..64")
        if not 0 <= self.reset < (1 << self.width):
            raise ValueError(f"field {self.name!r}: reset {self.reset!r} does not fit {self.width} bits")
        for k, v in self.values.items():
            if not 0 <= v < (1 << self.width):
                raise ValueError(f"field {self.name!r}: value {k}={v!r} does not fit {self.width} bits")


@dataclass(frozen=True)
class Reg:
    """A register: ``access`` is ``"rw"`` or ``"ro"`` (CPU view); fields pack from bit 0."""
    name: str
    access: str
    fields: tuple
    desc: str = ""
    strobe: bool = False

    def __post_init__(self):
        _check_name("register", self.name)
        if self.access not in ("rw", "ro"):
            raise ValueError(f"register {self.name!r}: access {self.access!r} is not 'rw' or 'ro'")
        if self.strobe and self.access != "rw":
            raise ValueError(f"register {self.name!r}: strobe needs access 'rw'")
        if not self.fields:
            raise ValueError(f"register {self.name!r} has no fields")
        names = [f.name for f in self.fields]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"register {self.name!r}: duplicate fields {sorted(dup)}")
        if self.width > 64:
            raise ValueError(f"register {self.name!r}: {self.width} bits exceed 64")

    @classmethod
    def simple(cls, name, access, width, desc="", reset=0, strobe=False, values=None):
        """A register of a single field with the register's name."""
        return cls(name, access, (Field(name, width, desc, reset, values or {}),), desc, strobe)

    @property
    def width(self):
        return sum(f.width for f in self.fields)

    @property
    def plain(self):
        """A single field named like the register: the core sees a plain integer, not a view."""
        return len(self.fields) == 1 and self.fields[0].name == self.name

    @property
    def shape(self):
        if self.plain:
            return unsigned(self.width)
        return data.StructLayout({f.name: f.width for f in self.fields})

    @property
    def init(self):
        return self.reset if self.plain else {f.name: f.reset for f in self.fields}

    def offsets(self):
        """``[(field, lsb)]`` in packing order."""
        out, lsb = [], 0
        for f in self.fields:
            out.append((f, lsb))
            lsb += f.width
        return out

    @property
    def reset(self):
        return sum(f.reset << lsb for f, lsb in self.offsets())


class RegisterMap:
    """The registers of one core, in address order.

    ``regs`` may contain ``(Reg, count)`` pairs: the register is replicated ``count`` times
    with the index appended to its name (``kp0``, ``kp1``...), e.g. one per motor.
    """

    def __init__(self, name, regs, desc=""):
        _check_name("core", name)
        self.name = name
        self.desc = desc
        expanded = []
        self.arrays = {}   # base name -> (count, Reg of index 0): replicated registers
        for item in regs:
            if isinstance(item, tuple):
                reg, count = item
                if not isinstance(count, int) or count < 1:
                    raise ValueError(f"{name}: register {reg.name!r} count {count!r} must be >= 1")
                self.arrays[reg.name] = (count, reg)
                for i in range(count):
                    # A single-field register keeps its field named like itself (stays plain).
                    fields = ((replace(reg.fields[0], name=f"{reg.name}{i}"),) if reg.plain
                              else reg.fields)
                    expanded.append(Reg(f"{reg.name}{i}", reg.access, fields, reg.desc, reg.strobe))
            elif isinstance(item, Reg):
                expanded.append(item)
            else:
                raise TypeError(f"{name}: {item!r} is not a Reg or (Reg, count)")
        names = [r.name for r in expanded]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"{name}: duplicate registers {dup}")
        self.regs = tuple(expanded)

    def __iter__(self):
        return iter(self.regs)

    def __getitem__(self, name):
        for r in self.regs:
            if r.name == name:
                return r
        raise KeyError(f"{self.name}: no register {name!r}")

    @property
    def csr_words(self):
        """32-bit CSR words the map occupies (LiteX places them consecutively, in order)."""
        return sum(-(-r.width // CSR_WIDTH) for r in self.regs)

    def signature(self):
        """Signature of the CSR side seen from the bus; a core uses ``In(map.signature())``."""
        members = {}
        for r in self.regs:
            if r.access == "rw":
                members[r.name] = Out(r.shape, init=r.init)
                if r.strobe:
                    members[f"{r.name}_stb"] = Out(1)
            else:
                members[r.name] = In(r.shape)
        return wiring.Signature(members)

    # --- generated artefacts -------------------------------------------------------------
    def c_header(self):
        """C constants that csr.h does not carry: enumerated values and register widths."""
        up = self.name.upper()
        lines = [f"/* Generated from cores' RegisterMap '{self.name}'. Do not edit. */",
                 f"#ifndef {up}_REGS_H", f"#define {up}_REGS_H", ""]
        for r in self.regs:
            lines.append(f"#define {up}_{r.name.upper()}_WIDTH {r.width}")
            for f, lsb in r.offsets():
                for k, v in f.values.items():
                    lines.append(f"#define {up}_{r.name.upper()}_{f.name.upper()}_{k.upper()} {v}")
        # Replicated registers sit one after the other (LiteX allocates CSRs in order), so
        # copy i of <base> is at CSR_<CORE>_<BASE>0_ADDR + i * <CORE>_<BASE>_STRIDE.
        for base, (count, reg) in self.arrays.items():
            b = f"{up}_{base.upper()}"
            lines += ["", f"#define {b}_COUNT {count}",
                      f"#define {b}_STRIDE {4 * -(-reg.width // CSR_WIDTH)}"]
            if not reg.plain:
                for f, lsb in reg.offsets():
                    lines += [f"#define {b}_{f.name.upper()}_OFFSET {lsb}",
                              f"#define {b}_{f.name.upper()}_SIZE {f.width}"]
                    for k, v in f.values.items():
                        lines.append(f"#define {b}_{f.name.upper()}_{k.upper()} {v}")
        lines += ["", f"#endif /* {up}_REGS_H */", ""]
        return "\n".join(lines)

    def markdown(self, addresses=None):
        """A register table; ``addresses`` maps ``<core>_<reg>`` to its CSR address (csr.json)."""
        out = [f"### `{self.name}`", ""]
        if self.desc:
            out += [self.desc, ""]
        out += ["| register | address | access | bits | field | description |",
                "|---|---|---|---|---|---|"]
        for r in self.regs:
            addr = ""
            if addresses is not None:
                a = addresses.get(f"{self.name}_{r.name}")
                addr = f"0x{a:08x}" if a is not None else "?"
            acc = r.access + (" (strobe)" if r.strobe else "")
            rname = r.name
            for f, lsb in r.offsets():
                bits = f"{lsb}" if f.width == 1 else f"{lsb + f.width - 1}:{lsb}"
                desc = f.desc + (" (" + ", ".join(f"{k}={v}" for k, v in f.values.items()) + ")"
                                 if f.values else "")
                out.append(f"| {rname} | {addr} | {acc} | {bits} | {f.name} | {desc} |")
                rname = addr = acc = ""
        return "\n".join(out) + "\n"
