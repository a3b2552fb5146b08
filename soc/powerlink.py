"""POWERLINK in the SoC: the PDO mapping between the CN assist and MyoControl, in gateware.

The CN assist (cores/powerlink/assist.py) answers each PReq with a PRes without the CPU; this
module is what makes that PRes carry MyoControl's measurements and what makes the PReq's
setpoints reach MyoControl within the same cycle, also without the CPU:

* setpoints: while the assist reports ``setpoints_valid`` (a PReq arrived since the firmware
  enabled it), MyoControl sees ``setpoint<m>`` and ``ctrl<m>.mode/.enable`` from the PReq
  instead of its CSRs (the other ctrl fields, e.g. the deadband, stay the CPU's).  PDO mode
  0..3 is MyoControl's mode (position, velocity, displacement, PWM); any other value disables
  the motor, as the firmware mapping in software/firmware/pl_cn.c does.
* feedback: the PRes motor record (position i32, velocity, displacement, current i16, status
  u16) from MyoControl's read-only registers; status = bit 0 enabled, 1 board absent, 2
  watchdog safe state, 3 output saturated, 4..5 mode (the firmware's encoding).
"""
from types import SimpleNamespace

from litex.gen import LiteXModule
from litex.soc.interconnect.csr import CSRStatus
from migen import Cat, Constant, Mux, Record, Signal
from migen.genlib.cdc import MultiReg

from cores.powerlink import frames
from cores.powerlink.pdo import PReqMotor, PResMotor

__all__ = ["pdo_overrides", "pdo_feedback", "RMII_LINK", "MN_SLOTS", "add_node_strap",
           "add_cn", "add_mn"]

# A MAC <-> PHY RMII pin set inside the SoC (migen Record layout).
RMII_LINK = [("tx_en", 1), ("tx_data", 2), ("crs_dv", 1), ("rx_data", 2)]
MN_SLOTS = 8           # PReq slots of the MN engine = the firmware MN's table (MN_MAX_CNS)


def _mac_pads(link, pads):
    """The MAC's side of an assist: RMII data from ``link``, but the PHY's management and
    reset pins (if ``pads`` has them) straight to the board: they bypass the assist."""
    ns = SimpleNamespace(tx_en=link.tx_en, tx_data=link.tx_data, crs_dv=link.crs_dv,
                         rx_data=link.rx_data)
    for name in ("rst_n", "mdc", "mdio"):
        if hasattr(pads, name):
            setattr(ns, name, getattr(pads, name))
    return ns


def _between(soc, name, comp, pads, ios=None, clock_pads=None):
    """``comp`` (an assist) between the RMII ``pads`` and a LiteEth MAC on RMII."""
    mac = Record(RMII_LINK)
    ios = dict(ios or {})
    ios.update({"pads__tx_en": pads.tx_en, "pads__txd": pads.tx_data,
                "pads__crs_dv": pads.crs_dv, "pads__rxd": pads.rx_data,
                "mac__tx_en": mac.tx_en, "mac__txd": mac.tx_data,
                "mac__crs_dv": mac.crs_dv, "mac__rxd": mac.rx_data})
    core = soc.add_amaranth_core(name, comp, ios=ios)
    soc.add_rmii_ethernet(_mac_pads(mac, pads), clock_pads=clock_pads)
    return core


def add_node_strap(soc, pins):
    """CSR ``plstrap_node``: the node id from ``pins`` (strap pins or a board's switches;
    synchronised, they are asynchronous inputs).  A non-zero id starts the firmware as that
    CN at boot (software/firmware/main.c)."""
    soc.plstrap = LiteXModule()
    soc.plstrap.node = CSRStatus(8, description="POWERLINK node id from the strap pins / "
                                                "switches (0: no automatic start)")
    sync = Signal(len(pins))
    soc.specials += MultiReg(pins, sync)
    soc.comb += soc.plstrap.node.status.eq(sync)


def add_cn(soc, pads, myo=None, clock_pads=None):
    """A CN: the PRes auto-response (``pl_cn`` core, cores/powerlink/assist.py) between
    LiteEth and the RMII ``pads``, with the PDO mapping to MyoControl in gateware.

    ``myo``: ``(regmap, motors, add)`` where ``add(overrides)`` adds MyoControl with those
    register overrides and returns its core; None for a CN without motors (zero feedback)."""
    from cores.powerlink.assist import CNAssist
    setpoints, valid = Signal(PReqMotor.size * frames.MOTORS), Signal()
    feedback = Signal(PResMotor.size * frames.MOTORS)
    if myo is not None:
        regmap, motors, add = myo
        motors = min(motors, frames.MOTORS)
        core = add(pdo_overrides(regmap, setpoints, valid, motors))
        soc.comb += feedback.eq(pdo_feedback(core, regmap, motors))
    return _between(soc, "pl_cn", CNAssist(), pads,
                    {"setpoints": setpoints, "setpoints_valid": valid, "feedback": feedback},
                    clock_pads=clock_pads)


def add_mn(soc, pads, clock_pads=None):
    """An MN: the isochronous engine (``pl_iso`` core, cores/powerlink/mn_iso.py: SoC on a
    clock grid, PReqs, PRes collection, SoA) between LiteEth and the RMII ``pads``."""
    from cores.powerlink.mn_iso import MNIso
    return _between(soc, "pl_iso", MNIso(n_slots=MN_SLOTS), pads,
                    {"timestamp": soc.timestamp.ports["count"]}, clock_pads=clock_pads)

_MODE_MAX = 3                          # MyoControl modes 0..3
_SP = PReqMotor.size                   # 40 bits per motor in the PReq payload


def _bits(regmap, reg, field):
    """(lsb, width) of ``field`` in register ``reg`` of ``regmap``."""
    for f, lsb in regmap[reg].offsets():
        if f.name == field:
            return lsb, f.width
    raise KeyError(f"{reg}.{field} is not in {regmap.name}'s register map")


def _slice(value, regmap, reg, field):
    lsb, width = _bits(regmap, reg, field)
    return value[lsb:lsb + width]


def pdo_overrides(regmap, setpoints, valid, motors=frames.MOTORS):
    """AmaranthCore ``overrides`` for MyoControl (``regmap``) from the assist's
    ``setpoints`` (480-bit PReq payload) while ``valid``."""
    ov = {}
    for m in range(motors):
        rec = setpoints[_SP * m:_SP * (m + 1)]
        mode = rec[32:40]
        ov[f"setpoint{m}"] = (valid, rec[:32])

        def ctrl(storage, mode=mode, reg=f"ctrl{m}"):
            ok = mode <= _MODE_MAX
            parts, at = [], 0
            for f, lsb in sorted(regmap[reg].offsets(), key=lambda p: p[1]):
                assert lsb == at, f"{reg}: fields are not contiguous"
                cpu = storage[lsb:lsb + f.width]
                if f.name == "mode":
                    parts.append(Mux(ok, mode[:f.width], cpu))
                elif f.name == "enable":
                    parts.append(ok)
                else:
                    parts.append(cpu)
                at = lsb + f.width
            return Cat(*parts)
        ov[f"ctrl{m}"] = (valid, ctrl)
    return ov


def pdo_feedback(myo, regmap, motors=frames.MOTORS):
    """The 1152-bit PRes payload (``Feedback`` layout) from MyoControl's AmaranthCore
    ``myo``; motors beyond MyoControl's count read as zero."""
    recs = []
    for m in range(frames.MOTORS):
        if m >= motors:
            recs.append(Constant(0, PResMotor.size))
            continue
        ctrl = myo.rw_values[f"ctrl{m}"]
        vc, dp, st = (myo.ro_values[f"{r}{m}"] for r in ("vel_cur", "disp_pwm", "status"))
        status = Cat(_slice(ctrl, regmap, f"ctrl{m}", "enable"),
                     _slice(st, regmap, f"status{m}", "absent"),
                     _slice(st, regmap, f"status{m}", "safe"),
                     _slice(st, regmap, f"status{m}", "saturated"),
                     _slice(ctrl, regmap, f"ctrl{m}", "mode"), Constant(0, 10))
        recs.append(Cat(myo.ro_values[f"position{m}"][:32],
                        _slice(vc, regmap, f"vel_cur{m}", "velocity"),
                        _slice(dp, regmap, f"disp_pwm{m}", "displacement"),
                        _slice(vc, regmap, f"vel_cur{m}", "current"),
                        status))
    return Cat(*recs)
