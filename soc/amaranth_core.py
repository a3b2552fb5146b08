"""Turn an Amaranth ``wiring.Component`` into a LiteX module.

The component is converted to Verilog (one file per instance, module name = instance name),
instantiated with ``migen.Instance`` and given one CSR per register of its
:class:`cores.regmap.RegisterMap`.  The CSR packing (``CSRField`` from bit 0 up) is the same
as the component's ``csr`` port packing (``lib.data.StructLayout`` from bit 0 up), so ports
line up bit for bit.  Every other port must be connected by the caller (``ios``) or is
exposed in :attr:`AmaranthCore.ports` for wiring to other modules; nothing is left floating
silently.
"""
import os
import re

from amaranth.back import verilog
from amaranth.lib import wiring
from migen import ClockSignal, Instance, Mux, ResetSignal, Signal
from litex.gen import LiteXModule
from litex.soc.interconnect.csr import AutoCSR, CSRField, CSRStatus, CSRStorage

__all__ = ["AmaranthCore", "component_ports"]


def component_ports(component):
    """``{verilog_port_name: (direction, width)}`` of a component, ``direction`` "i"/"o"."""
    ports = {}
    for path, member, value in component.signature.flatten(component):
        name = "__".join(str(p) for p in path)
        direction = "o" if member.flow == wiring.Out else "i"
        ports[name] = (direction, len(value.as_value() if hasattr(value, "as_value") else value))
    return ports


def _csr_fields(reg):
    return [CSRField(f.name, size=f.width, offset=lsb, reset=f.reset, description=f.desc or f.name,
                     values=[(str(v), k) for k, v in f.values.items()] or None)
            for f, lsb in reg.offsets()]


class AmaranthCore(LiteXModule, AutoCSR):
    """LiteX wrapper of one Amaranth component instance.

    Parameters
    ----------
    platform : litex platform (``add_source`` is called on it)
    component : ``wiring.Component`` with a ``regmap`` attribute and a ``csr`` member
    name : str, the instance name; also the Verilog module name and the CSR prefix
    out_dir : str, where the Verilog goes (build output)
    ios : dict, Verilog port name (e.g. ``"spi__sck"``) -> migen Signal / pad to connect
    regmap : the component's RegisterMap (default: ``component.regmap``)
    module : Verilog module name (default ``name``)
    overrides : dict, rw register name -> (select, value) migen signals: while ``select`` is
        high the core sees ``value`` instead of the CSR's storage (gateware that sets a register
        without the CPU, e.g. POWERLINK setpoints); the CSR itself keeps what the CPU wrote.
        ``value`` may be a function of the CSR's storage (to keep some fields from the CPU).

    ``self.ro_values[reg]`` is the signal each read-only register is read from (the core's
    output) and ``self.rw_values[reg]`` what the core sees of each rw register (storage or
    override), for other gateware that needs the same values without the CPU.
    """

    def __init__(self, platform, component, name, out_dir, ios=None, regmap=None, module=None,
                 overrides=None):
        if not re.match(r"^[a-z][a-z0-9_]*$", name):
            raise ValueError(f"instance name {name!r} must be lower_snake_case")
        regmap = regmap if regmap is not None else getattr(component, "regmap", None)
        self.regmap = regmap
        ios = dict(ios or {})
        ports = component_ports(component)
        unknown = sorted(set(ios) - set(ports))
        if unknown:
            raise ValueError(f"{name}: no such ports {unknown}; the component has {sorted(ports)}")

        module = module or name
        overrides = dict(overrides or {})
        os.makedirs(out_dir, exist_ok=True)
        text = verilog.convert(component, name=module, emit_src=False)
        self.verilog_file = os.path.join(out_dir, f"{module}.v")
        with open(self.verilog_file, "w") as f:
            f.write(text)
        platform.add_source(self.verilog_file)
        header = text[text.index(f"module {module}("):]
        header = header[:header.index(");")]
        has = set(re.findall(r"\b(\w+)\b", header))

        params = {}
        if "clk" in has:
            params["i_clk"] = ClockSignal("sys")
        if "rst" in has:
            params["i_rst"] = ResetSignal("sys")

        csr_ports = set()
        self.ro_values, self.rw_values = {}, {}
        if regmap is not None:
            for reg in regmap:
                kind = CSRStorage if reg.access == "rw" else CSRStatus
                args = dict(name=reg.name, description=reg.desc or reg.name)
                if reg.plain:
                    csr = kind(reg.width, reset=reg.reset, **args) if kind is CSRStorage \
                        else kind(reg.width, **args)
                else:
                    csr = kind(fields=_csr_fields(reg), **args)
                setattr(self, reg.name, csr)
                if reg.access == "rw":
                    if reg.name in overrides:
                        sel, value = overrides.pop(reg.name)
                        value = value(csr.storage) if callable(value) else value
                        seen = Signal(reg.width, name=f"{name}_{reg.name}_in")
                        self.comb += seen.eq(Mux(sel, value, csr.storage))
                        params[f"i_csr__{reg.name}"] = seen
                    else:
                        params[f"i_csr__{reg.name}"] = seen = csr.storage
                    self.rw_values[reg.name] = seen
                    csr_ports.add(f"csr__{reg.name}")
                    if reg.strobe:
                        params[f"i_csr__{reg.name}_stb"] = csr.re
                        csr_ports.add(f"csr__{reg.name}_stb")
                elif reg.plain:
                    params[f"o_csr__{reg.name}"] = csr.status
                    csr_ports.add(f"csr__{reg.name}")
                    self.ro_values[reg.name] = csr.status
                else:
                    # A CSRStatus with fields drives its status from the field signals itself:
                    # the core's output goes to the fields, never to status directly.
                    out = Signal(reg.width, name=f"{name}_{reg.name}_status")
                    for f, lsb in reg.offsets():
                        self.comb += getattr(csr.fields, f.name).eq(out[lsb:lsb + f.width])
                    params[f"o_csr__{reg.name}"] = out
                    csr_ports.add(f"csr__{reg.name}")
                    self.ro_values[reg.name] = out
        if overrides:
            raise ValueError(f"{name}: overrides {sorted(overrides)} are not rw registers")
        missing = sorted(p for p in ports if p.startswith("csr__") and p not in csr_ports)
        if missing:
            raise ValueError(f"{name}: csr ports {missing} are not in the component's regmap")

        # Ports not given by the caller become signals others can wire up (self.ports[...]).
        self.ports = {}
        for port, (direction, width) in ports.items():
            if port in csr_ports:
                continue
            sig = ios[port] if port in ios else Signal(width, name=f"{name}_{port}")
            self.ports[port] = sig
            params[f"{direction}_{port}"] = sig
        self.specials += Instance(module, **params)
