"""MN + 2 CNs on a bridge in a private namespace: boot, motor data, SDO, bad frames, CN loss
and return, then the whole capture checked by tshark. The tests share one network (module
fixture) and run in file order; each waits for its own preconditions with a bounded timeout."""
import re
import socket
import struct
import subprocess
import time

import pytest

from .conftest import CYCLE_US, cn_line, kv, wait_for

INJECT_MAC = bytes.fromhex("0252425900ee")   # the test's own "node": excluded from tshark checks
CN_MAC = {1: bytes.fromhex("025242590001"), 2: bytes.fromhex("025242590002")}


def state_of(node):
    return re.search(r"^state: (\S+)", node.cmd("pl status"), re.M).group(1)


def test_boot_to_operational(plnet):
    mn, cn1, cn2 = plnet.nodes
    # CN 1 with a short BasicEthernet timeout: with no MN yet it must fall back to
    # BASIC_ETHERNET, and leave it when the MN's first SoA arrives.
    assert "NOT_ACTIVE" in cn1.cmd("pl node 1 30000")
    wait_for("CN 1 BASIC_ETHERNET", lambda: state_of(cn1) == "BASIC_ETHERNET", 60)
    assert "NOT_ACTIVE" in cn2.cmd("pl node 2")
    # 0x1006 check: SoC 6.72 + 2 x (PReq 8.64 + firmware response 1000 - the IFG 0.96 in the
    # PReq's time + PRes 15.36) + SoA 6.72 + async MTU 123.04 us = 2182.56 us (the same
    # figure as cores.powerlink.frames.min_cycle_us): 2182 is refused and nothing starts
    out = mn.cmd("pl mn 2182 1 2")
    assert "error: cycle 2182 us (0x1006) too short for 2 CNs: needs >= 2183 us" in out, out
    # every refusal is said once: no second "error: pl failed" from the shell
    assert "error: pl failed" not in out, out
    assert mn.cmd("pl set 1 1 100") == "error: not running as MN (use 'pl mn ...')\n"
    assert mn.cmd("pl stats") == "error: not running as MN (use 'pl mn ...')\n"
    assert mn.cmd("pl mn 400 -m 5 1") == "error: bad MTU '5' (bytes, 300..1500)\n"
    assert mn.cmd("pl bogus") == "error: unknown 'pl bogus'\n"
    assert "role: none" in mn.cmd("pl status")
    out = mn.cmd(f"pl mn {CYCLE_US} 1 2")
    assert "role: MN" in out
    for cn in (1, 2):
        wait_for(f"CN {cn} OPERATIONAL at the MN",
                 lambda: cn_line(mn, cn).get("state") == "OPERATIONAL", 150)
    wait_for("MN OPERATIONAL", lambda: state_of(mn) == "OPERATIONAL", 30)
    assert state_of(cn1) == "OPERATIONAL" and state_of(cn2) == "OPERATIONAL"
    log1 = cn1.cmd("pl log")
    for step in ("NOT_ACTIVE -> BASIC_ETHERNET", "BASIC_ETHERNET -> PRE_OPERATIONAL_1",
                 "PRE_OPERATIONAL_1 -> PRE_OPERATIONAL_2",
                 "PRE_OPERATIONAL_2 -> READY_TO_OPERATE", "READY_TO_OPERATE -> OPERATIONAL"):
        assert step in log1, log1
    st = kv(mn.cmd("pl stats"))
    assert int(st["boot_to_operational_us"]) > 0
    # the boot wrote the cycle length into the CN's 0x1006
    assert f"= {CYCLE_US} " in cn2.cmd("pl od 0x1006 0")


def test_motor_setpoints_reflected(plnet):
    mn, cn1, cn2 = plnet.nodes
    assert mn.cmd("pl set 1 0 1000") == ""          # all 12 motors: 1000 + m
    assert mn.cmd("pl set 2 3 -77") == ""
    assert mn.cmd("pl set 2 5 40 1") == ""          # motor 5 in velocity mode: position ramps

    def reflected():
        m1 = mn.cmd("pl motors 1")
        m2 = mn.cmd("pl motors 2")
        ok1 = all(f"motor {m + 1}: position={1000 + m} " in m1 for m in range(12))
        return ok1 and "motor 3: position=-77 " in m2 and "motor 5: position=0 " not in m2 \
            and (m1, m2)
    m1, m2 = wait_for("PRes to carry the setpoints back", reflected, 60)
    assert "motor 5: position=0 velocity=40" not in m2 and "velocity=40 " in m2
    assert "status=0x0001" in m1 and "status=0x0011" in m2
    # the CN's own OD holds the setpoints it received in PReq
    assert "motor 12: setpoint=1011 mode=0 position=1011" in cn1.cmd("pl motors")


def test_sdo_read_write_abort(plnet):
    mn, cn1, cn2 = plnet.nodes
    aborts0 = int(kv(cn1.cmd("pl status"))["sdo_aborts"])
    assert "value=983441 (0xf0191)" in mn.cmd("pl sdo read 1 0x1000 0", 90)
    assert "value=1380057089 (0x52420001)" in mn.cmd("pl sdo read 1 0x1018 2", 90)
    assert f"value={CYCLE_US} " in mn.cmd("pl sdo read 2 0x1006 0", 90)
    assert "sdo: ok" in mn.cmd("pl sdo write 1 0x1C14 0 50000000", 90)
    assert "= 50000000 " in cn1.cmd("pl od 0x1C14 0")
    # unknown object, unknown subindex, read-only object: aborts with the DS 301 codes
    assert "abort 0x06020000" in mn.cmd("pl sdo read 1 0x2000 0", 90)
    assert "abort 0x06090011" in mn.cmd("pl sdo read 1 0x1018 9", 90)
    assert "abort 0x06010002" in mn.cmd("pl sdo write 1 0x1000 0 5", 90)
    assert int(kv(cn1.cmd("pl status"))["sdo_aborts"]) == aborts0 + 3
    assert state_of(cn1) == "OPERATIONAL"



def _few_cycles(mn):
    """Waits for 6 PRes of CN 1: the MN's bare ack after the last SDO answer is out by then
    (a `pl drop sdo` would take it for the next request otherwise)."""
    ok = int(cn_line(mn, 1)["pres_ok"])
    wait_for("a few more cycles", lambda: int(cn_line(mn, 1)["pres_ok"]) > ok + 5, 60)


def test_sdo_survives_lost_frames(plnet):
    """A lost request and a lost answer (dropped on purpose) are resent after SDO_RETRY_CYCLES
    and the transfer completes; a request asked again is answered, not executed twice."""
    mn, cn1, cn2 = plnet.nodes
    _few_cycles(mn)
    c0, m0 = kv(cn1.cmd("pl status")), kv(mn.cmd("pl status"))
    assert cn1.cmd("pl drop sdo 1") == ""          # the MN's request never reaches the CN
    assert "value=983441 (0xf0191)" in mn.cmd("pl sdo read 1 0x1000 0", 90)
    c1, m1 = kv(cn1.cmd("pl status")), kv(mn.cmd("pl status"))
    assert int(c1["injected_drops"]) == int(c0["injected_drops"]) + 1
    assert int(m1["sdo_resent"]) > int(m0["sdo_resent"])
    _few_cycles(mn)
    assert mn.cmd("pl drop sdo 1") == ""           # the CN's answer never reaches the MN
    assert "sdo: ok" in mn.cmd("pl sdo write 1 0x1C14 0 40000000", 90)
    c2, m2 = kv(cn1.cmd("pl status")), kv(mn.cmd("pl status"))
    assert int(m2["injected_drops"]) == int(m1["injected_drops"]) + 1
    assert int(c2["sdo_resent"]) > int(c1["sdo_resent"])   # the server repeated its answer
    assert "= 40000000 " in cn1.cmd("pl od 0x1C14 0")
    assert int(c2["sdo_aborts"]) == int(c1["sdo_aborts"])
    assert "usage: pl drop sdo" in mn.cmd("pl drop sdo x")

def test_sdo_bare_ack_not_answered(plnet):
    """After each answer the MN's client acknowledges it with a bare sequence-layer frame
    (no command layer, send sequence number unchanged), as a DS 301 client does: the server
    counts it and sends nothing (it used to repeat its last answer: a byte-identical
    duplicate for every ack). The capture check in test_capture_dissects_clean looks for
    such duplicates on the wire."""
    mn, cn1, cn2 = plnet.nodes
    few_cycles = lambda: _few_cycles(mn)  # noqa: E731
    few_cycles()              # the ack of the last test's transfer is out by now
    c0, m0 = kv(cn1.cmd("pl status")), kv(mn.cmd("pl status"))
    assert "value=983441 (0xf0191)" in mn.cmd("pl sdo read 1 0x1000 0", 90)
    wait_for("CN 1 to receive the MN's ack",
             lambda: int(kv(cn1.cmd("pl status"))["sdo_acks"]) > int(c0["sdo_acks"]), 60)
    few_cycles()
    c1, m1 = kv(cn1.cmd("pl status")), kv(mn.cmd("pl status"))
    assert int(c1["sdo_acks"]) == int(c0["sdo_acks"]) + 1
    assert c1["sdo_resent"] == c0["sdo_resent"], (c0, c1)          # nothing sent again
    assert m1["sdo_duplicates"] == m0["sdo_duplicates"], (m0, m1)  # nothing came twice


def test_short_preq_maps_covered_motors(plnet):
    """The MN sends CN 1 a PReq whose payload maps only motors 1..4 (20 bytes, `pl preq`,
    the frame padded to 60): a valid PReq, applied to exactly those motors (counted
    preq_short, not truncated); motors 5..12 keep their last setpoints."""
    mn, cn1, cn2 = plnet.nodes
    c0 = kv(cn1.cmd("pl status"))
    assert "usage: pl preq" in mn.cmd("pl preq 1 13")
    assert "usage: pl preq" in mn.cmd("pl preq 9 4")
    assert mn.cmd("pl preq 1 4") == ""
    assert mn.cmd("pl set 1 0 2000") == ""          # 2000 + m for all 12 in the MN
    out = wait_for("CN 1 motors 1..4 at 2000..2003",
                   lambda: (lambda o: "motor 4: setpoint=2003 " in o and o)(
                       cn1.cmd("pl motors")), 60)
    for m in range(1, 13):
        sp = 2000 + m - 1 if m <= 4 else 1000 + m - 1
        assert f"motor {m}: setpoint={sp} mode=0 position={sp}\n" in out, out
    pres = mn.cmd("pl motors 1")
    assert "motor 4: position=2003 " in pres and "motor 5: position=1004 " in pres, pres
    c1 = kv(cn1.cmd("pl status"))
    assert int(c1["preq_short"]) > int(c0["preq_short"]) and c1["truncated"] == c0["truncated"]
    assert mn.cmd("pl preq 1 12") == "" and mn.cmd("pl set 1 0 1000") == ""
    wait_for("CN 1 back at the full PReq", lambda: "motor 12: setpoint=1011 " in
             cn1.cmd("pl motors") and "motor 1: setpoint=1000 " in cn1.cmd("pl motors"), 60)


def _frame(dst_mac, mtyp, dst, src, body, pad=True):
    f = dst_mac + INJECT_MAC + b"\x88\xab" + bytes([mtyp, dst, src]) + body
    return f + b"\0" * (60 - len(f)) if pad and len(f) < 60 else f


def test_bad_frames_rejected_and_counted(plnet):
    mn, cn1, cn2 = plnet.nodes
    c0 = kv(cn1.cmd("pl status"))
    m0 = kv(mn.cmd("pl status"))
    st0 = kv(mn.cmd("pl stats"))
    ok0 = int(cn_line(mn, 1)["pres_ok"])
    frames = [
        # PReq whose size field (200) is larger than the frame: truncated
        _frame(CN_MAC[1], 0x03, 1, 240, b"\0\x01\0\0\0" + struct.pack("<H", 200) + b"\x55" * 20),
        # PReq with a full-size payload but 8 bytes short (frame ends early): truncated
        _frame(CN_MAC[1], 0x03, 1, 240, b"\0\x01\0\0\0" + struct.pack("<H", 60) + b"\x66" * 52),
        # oversized: 1600 bytes (> 1514) on the wire (the namespace's links allow MTU 1600)
        _frame(CN_MAC[1], 0x06, 1, 240, b"\x05" + b"\0" * 1582),
        # undefined message types
        _frame(CN_MAC[1], 0x02, 1, 240, b""),
        _frame(CN_MAC[1], 0x7F, 1, 240, b""),
        # NMT command 0x77 does not exist: rejected, the CN stays OPERATIONAL
        _frame(bytes.fromhex("01111e000004"), 0x06, 1, 240, b"\x04\x77"),
        # SDO "connection valid" without an init handshake: sequence error
        _frame(bytes.fromhex("01111e000004"), 0x06, 1, 0xEE, b"\x05\x0a\x0a"),
        # a StatusResponse (to 255, as DS 301 sends it) of "CN 1" showing PRE_OPERATIONAL_1
        # that no SoA asked for: the MN takes such answers only from the node it invited
        _frame(bytes.fromhex("01111e000004"), 0x06, 255, 1,
               b"\x02\0\0\x1d" + b"\0" * 52),
        # a PRes of CN 1 whose size field exceeds the frame (multicast: the MN counts it as
        # truncated; the CNs drop every PRes after its header: `ignored`, not examined)
        _frame(bytes.fromhex("01111e000002"), 0x04, 255, 1, b"\xfd\0\0\0\0" +
               struct.pack("<H", 1400)),
    ]
    # spaced out: the MAC has ETH_RX_SLOTS RX slots, a burst can be dropped in gateware (as
    # hw_dropped, but then we could not tell which frame got which verdict)
    with plnet.raw_socket() as s:
        for f in frames:
            s.send(f)
            time.sleep(0.5)
    want = {"truncated": 2, "oversized": 1, "bad_mtyp": 2, "nmt_rejected": 1,
            "sdo_seq_errors": 1}

    seen = {}

    def counted():
        c = kv(cn1.cmd("pl status"))
        seen.update({k: int(c[k]) - int(c0[k]) for k in want})
        return seen == want and c
    c = wait_for("CN 1 to count the bad frames", counted, 60, lambda: seen)
    assert seen == want
    assert int(c["rx_pl"]) > int(c0["rx_pl"])
    m = wait_for("MN to count the truncated PRes",
                 lambda: (lambda m: int(m["truncated"]) > int(m0["truncated"]) and m)(
                     kv(mn.cmd("pl status"))), 60)
    assert int(kv(mn.cmd("pl stats"))["uninvited"]) == int(st0["uninvited"]) + 1
    # the bad PReqs carried 0x55/0x66 "setpoints": nothing of it may have been applied
    assert "motor 1: setpoint=1000 mode=0 position=1000" in cn1.cmd("pl motors")
    assert state_of(cn1) == "OPERATIONAL"
    wait_for("the cycle to go on", lambda: int(cn_line(mn, 1)["pres_ok"]) > ok0 + 3, 60)
    assert cn_line(mn, 1)["state"] == "OPERATIONAL" and cn_line(mn, 1)["losses"] == "0"


def test_cn_loss_and_return(plnet):
    mn, cn1, cn2 = plnet.nodes
    cn2.kill()
    wait_for("the MN to detect CN 2 lost", lambda: cn_line(mn, 2).get("losses") == "1", 60)
    assert "CN 2 lost (PRes timeout)" in mn.cmd("pl log")
    ok1 = int(cn_line(mn, 1)["pres_ok"])
    wait_for("CN 1 to stay in the cycle", lambda: int(cn_line(mn, 1)["pres_ok"]) > ok1 + 3, 60)
    assert cn_line(mn, 1)["state"] == "OPERATIONAL"
    cn2.start()
    cn2.cmd("pl node 2")
    wait_for("CN 2 re-booted to OPERATIONAL",
             lambda: (lambda c: c.get("state") == "OPERATIONAL" and c.get("boots") == "2")(
                 cn_line(mn, 2)), 150)
    # the MN kept CN 2's setpoints: the new CN instance reflects them again
    wait_for("CN 2 setpoints after return",
             lambda: "motor 3: position=-77 " in mn.cmd("pl motors 2"), 60)
    assert cn_line(mn, 1)["losses"] == "0"
    st = kv(mn.cmd("pl stats"))
    assert int(st["cycles"]) > 50


def test_cn_fallback_noticed_and_rebooted(plnet):
    """CN 1 restarts (`pl node 1`) with `pl fault fallback`: at its first PReq in
    READY_TO_OPERATE it answers, then resets its communication (what an openPOWERLINK CN
    does with a PReq beyond its 0x1F98/4 limit) and climbs back to PRE_OPERATIONAL_2 on the
    next SoC.  The MN, at step start (StartNode sent on its PRes in READY_TO_OPERATE), sees
    PRE_OPERATIONAL_2 in the next PRes: counted (fallbacks), logged and booted again from
    IdentRequest - in the very cycle that PRes came, and OPERATIONAL again within 60 MN
    cycles of it."""
    mn, cn1, cn2 = plnet.nodes
    l0 = cn_line(mn, 1)
    assert "usage (CN): pl fault fallback" in mn.cmd("pl fault fallback")
    assert "NOT_ACTIVE" in cn1.cmd("pl node 1")
    assert cn1.cmd("pl fault fallback") == ""
    wait_for("CN 1 OPERATIONAL again after its fallback", lambda: (lambda c: c.get(
        "state") == "OPERATIONAL" and int(c["boots"]) == int(l0["boots"]) + 1)(
        cn_line(mn, 1)), 200)
    c = cn_line(mn, 1)
    # the fault's fallback, and the restart's if the MN saw its PRes in PRE_OPERATIONAL_2
    # before 3 missed PRes (then it is a PRes timeout, counted in losses only)
    assert int(c["fallbacks"]) - int(l0["fallbacks"]) in (1, 2), (l0, c)
    assert int(c["retries"]) > int(l0["retries"]), (l0, c)
    log = mn.cmd("pl log")
    assert "CN 1 fell back to PRE_OPERATIONAL_2" in log and \
        "CN 1 fell back at step start" in log, log
    fb = re.findall(r"CN 1 booted again: retry \d+, cycle (\d+)", log)
    up = re.findall(r"CN 1 OPERATIONAL \(cycle (\d+)\)", log)
    assert fb and up, log
    assert 0 < int(up[-1]) - int(fb[-1]) <= 60, (fb, up)
    assert "fault: comm reset in READY_TO_OPERATE" in cn1.cmd("pl log")
    assert state_of(cn1) == "OPERATIONAL" and cn_line(mn, 2)["state"] == "OPERATIONAL"


def _sdo_frames(pcap):
    """(src node, dst node, bytes 14..59) of every SDO ASnd in a classic pcap (dumpcap -P)."""
    raw = open(pcap, "rb").read()
    at, out = 24, []
    while at + 16 <= len(raw):
        incl = struct.unpack("<I", raw[at + 8:at + 12])[0]
        d = raw[at + 16:at + 16 + incl]
        at += 16 + incl
        if len(d) >= 60 and d[12:14] == b"\x88\xab" and d[14] == 6 and d[17] == 5 and \
                d[6:12] != INJECT_MAC:
            out.append((d[16], d[15], d[14:60]))
    return out


def _tshark(pcap, *args):
    r = subprocess.run(["tshark", "-r", pcap, *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_capture_dissects_clean(plnet):
    plnet.stop_capture()
    pcap = plnet.capture_path
    own = f"eth.src != {INJECT_MAC.hex(':')} && epl"
    bad = _tshark(pcap, "-Y", f"({own}) && (_ws.malformed || _ws.expert.severity >= warning)")
    assert bad == "", bad
    rows = [ln.split("\t") for ln in _tshark(
        pcap, "-Y", own, "-T", "fields", "-e", "epl.mtyp", "-e", "epl.soa.svid",
        "-e", "epl.asnd.svid", "-e", "epl.pres.stat", "-e", "epl.asnd.nmtcommand.cid",
        "-e", "epl.asnd.ires.state", "-e", "epl.asnd.sdo.cmd.abort.code",
        "-e", "epl.asnd.sdo.cmd.data.index").splitlines()]
    assert len(rows) > 200
    col = lambda i: {r[i] for r in rows if len(r) > i and r[i]}  # noqa: E731
    assert {"1", "3", "4", "5", "6"} <= col(0)                  # SoC PReq PRes SoA ASnd
    assert {"1", "2", "255"} <= {str(int(v, 0)) for v in col(1)}  # Ident, Status, Unspecified
    assert {1, 2, 4, 5} <= {int(v, 0) for v in col(2)}          # IdentResp StatusResp NMT SDO
    assert {0x5D, 0x6D, 0xFD} <= {int(v, 0) for v in col(3)}    # PRes: PreOp2, RTO, Operational
    assert {0x21, 0x24} <= {int(v, 0) for v in col(4)}          # StartNode, EnableReadyToOperate
    assert 0x1D in {int(v, 0) for v in col(5)}                  # IdentResponse in PreOp1
    # tshark 4.0's abort.code field holds only the low byte: check its decoded text instead
    aborts = _tshark(pcap, "-Y", "epl.asnd.sdo.cmd.abort == 1", "-O", "epl")
    assert "Object does not exist in the object dictionary. (0x6020000)" in aborts
    assert "Sub-index does not exist. (0x6090011)" in aborts
    assert 0x1006 in {int(v, 0) for v in col(7)}                # boot config: NMT_CycleLen
    # no SDO answer on the wire twice unless its request came twice: each MN ack (a frame
    # with no command whose send sequence number did not move) got no answer
    last, dups, repeats, acks = {}, 0, 0, 0
    for src, dst, b in _sdo_frames(pcap):
        if src == 240:
            prev = last.get(("mn", dst))
            repeats += prev == b
            acks += b[11] == 0 and prev is not None and b[5] == prev[5] and b[5] & 3 == 2
            last[("mn", dst)] = b
        else:
            dups += last.get(("cn", src)) == b
            last[("cn", src)] = b
    assert acks >= 1 and dups <= repeats, (acks, dups, repeats)
    # the injected bad frames really are bad in tshark's eyes, too (the test is not blind)
    inj = _tshark(pcap, "-Y", f"eth.src == {INJECT_MAC.hex(':')}", "-T", "fields",
                  "-e", "frame.len")
    assert "1600" in inj.split()


def test_lost_operational_cn_is_reset_and_rebooted(plnet):
    """CN 1 answers none of its next 4 PReqs (`pl fault mute 4`) but stays OPERATIONAL
    itself (it still gets every SoC): the MN loses it after 3 misses and identifies it again;
    its IdentResponse says OPERATIONAL, so the MN sends NMTResetCommunication and boots it to
    OPERATIONAL again. Before, the status step waited for a PRE_OPERATIONAL_2 that never came
    and the CN stayed out of the cycle for ever (seen in a loaded CI run)."""
    mn, cn1, cn2 = plnet.nodes
    l0 = cn_line(mn, 1)
    assert "pl fault mute <n 1..1000>" in cn1.cmd("pl fault mute 0")
    assert cn1.cmd("pl fault mute 4") == ""
    wait_for("CN 1 lost and OPERATIONAL again", lambda: (lambda c: c.get(
        "state") == "OPERATIONAL" and int(c["losses"]) == int(l0["losses"]) + 1 and
        int(c["boots"]) == int(l0["boots"]) + 1)(cn_line(mn, 1)), 200)
    log = mn.cmd("pl log")
    assert "CN 1 lost (PRes timeout)" in log, log
    assert "CN 1 still OPERATIONAL: reset communication" in log, log
    assert "CN 1: nmt command 0x29" in log, log
    assert state_of(cn1) == "OPERATIONAL"
    ok = int(cn_line(mn, 1)["pres_ok"])
    wait_for("CN 1 back in the cycle", lambda: int(cn_line(mn, 1)["pres_ok"]) > ok + 3, 60)
