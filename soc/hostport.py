"""The MN's host port: a second Ethernet PHY with LiteEth's UDP/IP stack, apart from the
POWERLINK segment (issue 15, docs/host.md "MN side").

    PC --> LiteEth hybrid MAC --+-- for the MN's MAC: LiteEthUDPIPCore (ARP, ICMP, IP, UDP)
                                |     +-- 1234: LiteEthEtherbone -> wishbone
                                |     `-- 5005: HostMailbox -> firmware
                                `-- for any other MAC (and broadcast): hostethmac slots ->
                                      firmware (virtual Ethernet bridge, pl_veth_mn.c)

Why a mailbox and not LiteEth's MAC for the CPU: the POWERLINK firmware polls its own MAC on
the real-time path; the host port must cost it nothing while no datagram is there (one CSR
read per loop), and ARP/IP/UDP in gateware means the CPU never sees a frame for the MN that
is not a command. The bridge's frames (for the CNs) wait in LiteEth's own slots until the MN's
next async slot: one status read per cycle.

The mailbox (HostMailbox) holds ONE received datagram until the firmware releases it; a
datagram that arrives while it is full, or that is longer than the RX buffer, is dropped and
counted here. The firmware writes a reply into the TX buffer and starts it to the address and
port it chooses (the last accepted sender). Both buffers are plain memory on the CPU's bus.
"""
from litex.gen import LiteXModule
from litex.soc.integration.soc import SoCRegion
from litex.soc.interconnect import wishbone
from litex.soc.interconnect.csr import CSR, CSRField, CSRStatus, CSRStorage
from migen import ClockDomain, ClockDomainsRenamer, ClockSignal, FSM, If, Memory, NextState, \
    NextValue, ResetSignal, Signal

from software.host import protocol

__all__ = ["MN_HOST_IP", "MN_HOST_MAC", "SIM_PC_IP", "RX_BYTES", "TX_BYTES", "HostMailbox",
           "add_host_port"]

# The MN's address on the host port: the contract's (the PC library uses the same values)
MN_HOST_IP, MN_HOST_MAC, SIM_PC_IP = protocol.MN_HOST_IP, protocol.MN_HOST_MAC, protocol.SIM_PC_IP

# RX: a command is at most protocol.MAX_COMMAND (784) bytes; a longer one up to RX_BYTES still
# reaches the firmware so it is counted there as `oversized`, beyond it the gateware drops it.
RX_BYTES = 1024
TX_BYTES = 2048                   # feedback parts are <= protocol.MAX_DATAGRAM (1472) bytes


class HostMailbox(LiteXModule):
    """RX/TX datagram buffers between a LiteEth UDP user port (``port``: source/sink of
    eth_udp_user_description(32)) and the CPU: ``rx_mem`` / ``tx_mem`` (32-bit words, little-
    endian bytes, the CPU's byte order) and the CSRs below. One clock domain (sys)."""
    # the buffers are memories on the CPU's bus (add_host_port), not CSR memories as well
    autocsr_exclude = {"rx_mem", "tx_mem"}

    def __init__(self, port, udp_port, rx_bytes=RX_BYTES, tx_bytes=TX_BYTES):
        for name, n in (("rx_bytes", rx_bytes), ("tx_bytes", tx_bytes)):
            if n < 64 or n & (n - 1):
                raise ValueError(f"HostMailbox {name} must be a power of two >= 64, not {n!r}")
        lw = max(rx_bytes, tx_bytes).bit_length()
        self.rx_mem = Memory(32, rx_bytes // 4, name="host_rx")
        self.tx_mem = Memory(32, tx_bytes // 4, name="host_tx")

        self.rx_status = CSRStatus(fields=[
            CSRField("full", 1, description="a datagram waits in rx_mem (release it)"),
            CSRField("length", lw, offset=16, description="its UDP payload, bytes")])
        self.rx_ip = CSRStatus(32, description="its source IPv4 address")
        self.rx_port = CSRStatus(16, description="its source UDP port")
        self.rx_release = CSR()
        self.rx_release.description = "write: rx_mem is free for the next datagram"
        self.rx_count = CSRStatus(32, description="datagrams taken into rx_mem")
        self.rx_dropped_full = CSRStatus(32, description="dropped: rx_mem was still full")
        self.rx_dropped_long = CSRStatus(32, description=f"dropped: longer than {rx_bytes} B")
        self.tx_ip = CSRStorage(32, description="destination IPv4 address of the TX datagram")
        self.tx_port = CSRStorage(16, description="its destination UDP port")
        self.tx_length = CSRStorage(lw, description=f"its payload, bytes (1..{tx_bytes})")
        self.tx_start = CSR()
        self.tx_start.description = "write: send tx_mem[0:tx_length] (ignored while busy)"
        self.tx_busy = CSRStatus(description="sending: tx_mem must not be written")
        self.tx_count = CSRStatus(32, description="datagrams sent")

        # # #

        src, sink = port.source, port.sink
        # RX: one 32-bit word per beat (the port is 32 bits wide, first byte in bits 7:0:
        # the CPU's little-endian order)
        wr = self.rx_mem.get_port(write_capable=True)
        self.specials += wr          # (the memories are specials of their wishbone.SRAM)
        full, count, length = Signal(), Signal(lw), Signal(lw)
        self.comb += [wr.adr.eq(count), wr.dat_w.eq(src.data),
                      self.rx_status.fields.full.eq(full),
                      self.rx_status.fields.length.eq(length)]
        self.sync += If(self.rx_release.re, full.eq(0))
        self.rx_fsm = fsm = FSM()
        fsm.act("IDLE",
            If(src.valid,
                If(full,
                    NextValue(self.rx_dropped_full.status, self.rx_dropped_full.status + 1),
                    NextState("DROP"),
                ).Elif(src.length > rx_bytes,
                    NextValue(self.rx_dropped_long.status, self.rx_dropped_long.status + 1),
                    NextState("DROP"),
                ).Else(
                    NextValue(count, 0),
                    NextValue(length, src.length),
                    NextValue(self.rx_ip.status, src.ip_address),
                    NextValue(self.rx_port.status, src.src_port),
                    NextState("STORE"))))
        fsm.act("STORE",
            src.ready.eq(1),
            If(src.valid,
                wr.we.eq(1),
                NextValue(count, count + 1),
                If(src.last,
                    NextValue(self.rx_count.status, self.rx_count.status + 1),
                    NextState("IDLE"))))
        fsm.act("DROP", src.ready.eq(1), If(src.valid & src.last, NextState("IDLE")))
        # full is set by the last beat, cleared by the CPU (which releases only a full buffer)
        self.sync += If(fsm.ongoing("STORE") & src.valid & src.last, full.eq(1))

        # TX: the read port's address runs one word ahead (synchronous RAM: the word of the
        # next beat is read while the current one is offered)
        rd = self.tx_mem.get_port()
        self.specials += rd
        at, nxt, words = Signal(lw), Signal(lw), Signal(lw)
        n = self.tx_length.storage
        self.comb += [nxt.eq(at + (sink.valid & sink.ready)), rd.adr.eq(nxt),
                      words.eq((n + 3) >> 2)]
        self.comb += [sink.data.eq(rd.dat_r), sink.last.eq(at == words - 1),
                      sink.last_be.eq(1 << (n - 1)[:2]),
                      sink.src_port.eq(udp_port), sink.dst_port.eq(self.tx_port.storage),
                      sink.ip_address.eq(self.tx_ip.storage), sink.length.eq(n)]
        self.tx_fsm = tfsm = FSM()
        tfsm.act("IDLE",
            If(self.tx_start.re & (n != 0) & (n <= tx_bytes), NextState("SEND")))
        tfsm.act("SEND",
            self.tx_busy.status.eq(1),
            sink.valid.eq(1),
            If(sink.ready,
                If(sink.last,
                    NextValue(self.tx_count.status, self.tx_count.status + 1),
                    NextState("IDLE"))))
        # at is 0 in IDLE, so rd already presents word 0 on the first SEND clock
        self.sync += If(tfsm.ongoing("IDLE"), at.eq(0)).Elif(sink.valid & sink.ready,
                                                              at.eq(at + 1))


def add_host_port(soc, phy, ip_address=MN_HOST_IP, mac_address=MN_HOST_MAC, sim=False):
    """Host port on ``phy`` (a LiteEth PHY whose clock domains are eth_rx/eth_tx, as every
    LiteEth PHY makes them): LiteX's own Etherbone on UDP ETHERBONE_PORT, the mailbox
    (CSRs ``hostport_*``, memories ``hostrx`` / ``hosttx``) on UDP COMMAND_PORT, and the
    virtual Ethernet bridge's MAC (``hostethmac``, LiteEth's wishbone slots).

    The PHY's domains are renamed to hosteth_rx/_tx: the POWERLINK MAC's PHY already owns
    eth_rx/eth_tx, and the two ports never share a clock domain or a frame.

    LiteEth's hybrid MAC (what LiteX's ``add_etherbone(with_ethmac=True)`` builds, which
    cannot be called here: it names its MAC ``ethmac``, the POWERLINK MAC's name): frames for
    the MN's own MAC (and broadcast) go to the UDP/IP core, every frame not for it (and
    broadcast) to the CPU's slots - the PC's frames for the CNs (pl_veth_mn.c)."""
    from liteeth.core import LiteEthUDPIPCore
    from liteeth.frontend.etherbone import LiteEthEtherbone

    soc.hostethphy = ClockDomainsRenamer({"eth_rx": "hosteth_rx", "eth_tx": "hosteth_tx"})(phy)
    core = LiteEthUDPIPCore(phy=phy, mac_address=mac_address, ip_address=ip_address,
                            clk_freq=soc.clk_freq, dw=8, with_ip_broadcast=True,
                            interface="hybrid", endianness=soc.cpu.endianness)
    core = ClockDomainsRenamer({"eth_tx": "hosteth_tx", "eth_rx": "hosteth_rx"})(core)
    core.autocsr_exclude = {"mac"}          # its CSRs are hostethmac's (below)
    soc.add_module(name="ethcore_hostbone", module=core)
    soc.cd_hostbone = ClockDomain("hostbone")
    soc.comb += [soc.cd_hostbone.clk.eq(ClockSignal("sys")),
                 soc.cd_hostbone.rst.eq(ResetSignal("sys"))]
    soc.hostbone = LiteEthEtherbone(core.udp, protocol.ETHERBONE_PORT, buffer_depth=16,
                                    cd="hostbone")
    soc.bus.add_master(name="hostbone", master=soc.hostbone.wishbone.bus)
    if not sim:
        cd = getattr(phy, "crg", phy)
        soc.platform.add_period_constraint(cd.cd_eth_rx.clk, 1e9 / phy.rx_clk_freq)
        soc.platform.add_false_path_constraints(soc.crg.cd_sys.clk, cd.cd_eth_rx.clk)
        if cd.cd_eth_tx.clk is not cd.cd_eth_rx.clk:
            soc.platform.add_period_constraint(cd.cd_eth_tx.clk, 1e9 / phy.tx_clk_freq)
            soc.platform.add_false_path_constraints(soc.crg.cd_sys.clk, cd.cd_eth_tx.clk)
    # the bridge's slots: RX (frames from the PC) then TX, uncached memory on the CPU's bus
    soc.hostethmac = mac = core.mac
    rx = mac.rx_slots.constant * mac.slot_size.constant
    tx = mac.tx_slots.constant * mac.slot_size.constant
    soc.bus.add_region("hostethmac", SoCRegion(size=rx + tx, linker=True, cached=False))
    base = soc.bus.regions["hostethmac"].origin
    soc.bus.add_slave(name="hostethmac_rx", slave=mac.bus_rx,
                      region=SoCRegion(origin=base, size=rx, linker=True, cached=False))
    soc.bus.add_slave(name="hostethmac_tx", slave=mac.bus_tx,
                      region=SoCRegion(origin=base + rx, size=tx, linker=True, cached=False))
    # the mailbox runs on sys; its own domain name keeps the core's renamer off it
    soc.cd_hostport = ClockDomain("hostport")
    soc.comb += [soc.cd_hostport.clk.eq(ClockSignal("sys")),
                 soc.cd_hostport.rst.eq(ResetSignal("sys"))]
    # 32 bits wide on the mailbox's side: the clock-domain crossing inside the crossbar then
    # runs at a quarter of the byte rate; at 8 bits its FIFO leaves gaps in a TX frame (the
    # sim's ethernet module, like a PHY, ends a frame at the first gap)
    port = core.udp.crossbar.get_port(protocol.COMMAND_PORT, dw=32, cd="hostport")
    soc.hostport = mb = ClockDomainsRenamer("hostport")(HostMailbox(port, protocol.COMMAND_PORT))
    # the CPU reads RX and writes TX: one write port per memory (simple dual-port RAM)
    for name, mem, ro in (("hostrx", mb.rx_mem, True), ("hosttx", mb.tx_mem, False)):
        sram = wishbone.SRAM(mem, read_only=ro)
        setattr(soc, f"{name}_sram", sram)
        soc.bus.add_slave(name=name, slave=sram.bus,
                          region=SoCRegion(size=mem.depth * 4, mode="r" if ro else "rw",
                                           cached=False))
    return mb
