"""Cycle-accurate POWERLINK network: one MN, ``n_cns`` CNs and a hub in ONE clock domain.

::

    MNNode --port0--+
    CNNode 0 -port1-+  Hub (delay clocks per hop)      CN i: RMIIRx -> CNResponder -> RMIITx
    ...             |                                   plant i: setpoints -> feedback
    CNNode n-1 -----+

Every node runs from the same simulated 50 MHz clock, so every frame, gap and turnaround is
exact to the clock (20 ns); real networks add PHY latency and clock tolerance, not modelled.
Each CN's motor values come from a tiny plant in gateware, like the firmware's placeholder
model: on ``setpoints_stb`` mode 1 sets velocity = setpoint and integrates it into position,
mode 2 sets displacement, any other mode sets position = setpoint and velocity = the
difference to the last position; status = 1 | mode << 4; current counts the applied
setpoints.  ``cn_alive[i]`` low mutes CN i's TX (a cable pulled), high brings it back.

Ports: the :class:`~.mn_timer.MNTimer` ports under their own names (``cycle_ticks``,
``setpoints``, ``feedback``, ``lost``, ...), ``cn_alive``, per CN ``cn_setpoints``,
``cn_stb``, ``cn_preq_ok``, ``cn_preq_rejected``, ``cn_pres_sent``, ``cn_soc_seen``,
``cn_latency``; ``collisions``; and the frame tap: ``tap_en``/``tap_txd`` = each hub port's
input (port 0 the MN, port i+1 CN i) for a decoder (:mod:`.tap`) outside.
"""
from amaranth.hdl import Module, Signal, unsigned
from amaranth.lib import data, wiring
from amaranth.lib.wiring import In, Out

from . import frames
from .cn_responder import CNNode
from .hub import Hub
from .mn_timer import MNNode
from .pdo import Setpoints

__all__ = ["PLNetwork"]

_CN_COUNTERS = ("preq_ok", "preq_rejected", "pres_sent", "soc_seen", "latency")


class PLNetwork(wiring.Component):
    """``n_cns`` (1..32) CNs with node ids 1..n_cns; ``hub_delay`` clocks per hop."""

    def __init__(self, n_cns, hub_delay=23, mac_prefix=frames.MAC_PREFIX):
        if not isinstance(n_cns, int) or not 1 <= n_cns <= 32:
            self._MustUse__silence = True
            raise ValueError(f"PLNetwork n_cns must be an integer in 1..32, not {n_cns!r}")
        self.n = n_cns
        self.mn = MNNode(n_cns, mac_prefix)
        self.cns = [CNNode(mac_prefix) for _ in range(n_cns)]
        self.hub = Hub(n_cns + 1, hub_delay)
        members = {}
        for name, member in self.mn.signature.members.items():
            if name != "rmii":
                members[name] = member
        u16n = data.ArrayLayout(unsigned(16), n_cns)
        members.update(
            cn_alive=In(n_cns, init=(1 << n_cns) - 1),
            cn_setpoints=Out(data.ArrayLayout(Setpoints, n_cns)), cn_stb=Out(n_cns),
            collisions=Out(16),
            tap_en=Out(n_cns + 1), tap_txd=Out(2 * (n_cns + 1)))
        for c in _CN_COUNTERS:
            members[f"cn_{c}"] = Out(u16n)
        super().__init__(members)

    def elaborate(self, platform):
        m = Module()
        m.submodules.mn = mn = self.mn
        m.submodules.hub = hub = self.hub
        for name, member in self.mn.signature.members.items():
            if name == "rmii":
                continue
            if member.flow == In:
                m.d.comb += getattr(mn, name).eq(getattr(self, name))
            else:
                m.d.comb += getattr(self, name).eq(getattr(mn, name))
        m.d.comb += self.collisions.eq(hub.collisions)
        nodes = [mn.rmii]
        for i, cn in enumerate(self.cns):
            m.submodules[f"cn{i}"] = cn
            m.d.comb += [cn.node_id.eq(i + 1), cn.enable.eq(1),
                         cn.nmt_status.eq(frames.ST_OPERATIONAL),
                         cn.pres_flags.eq(frames.FL_RD),
                         self.cn_setpoints[i].eq(cn.setpoints),
                         self.cn_stb[i].eq(cn.setpoints_stb)]
            for c in _CN_COUNTERS:
                m.d.comb += getattr(self, f"cn_{c}")[i].eq(getattr(cn, c))
            self._plant(m, i, cn)
            nodes.append(cn.rmii)
        for p, rmii in enumerate(nodes):
            hp = hub.port(p)
            alive = 1 if p == 0 else self.cn_alive[p - 1]
            m.d.comb += [hp.tx_en.eq(rmii.tx_en & alive), hp.txd.eq(rmii.txd),
                         rmii.crs_dv.eq(hp.crs_dv), rmii.rxd.eq(hp.rxd),
                         self.tap_en[p].eq(hp.tx_en), self.tap_txd[2 * p:2 * p + 2].eq(hp.txd)]
        return m

    def _plant(self, m, i, cn):
        applied = Signal(16, name=f"applied{i}")
        for k in range(frames.MOTORS):
            sp, fb = cn.setpoints[k], cn.feedback[k]
            with m.If(cn.setpoints_stb):
                with m.Switch(sp.mode):
                    with m.Case(1):
                        m.d.sync += [fb.velocity.eq(sp.setpoint),
                                     fb.position.eq(fb.position + sp.setpoint)]
                    with m.Case(2):
                        m.d.sync += fb.displacement.eq(sp.setpoint)
                    with m.Default():
                        m.d.sync += [fb.position.eq(sp.setpoint),
                                     fb.velocity.eq(sp.setpoint - fb.position)]
                m.d.sync += [fb.status.eq(1 | (sp.mode << 4)), fb.current.eq(applied + 1)]
        with m.If(cn.setpoints_stb):
            m.d.sync += applied.eq(applied + 1)
