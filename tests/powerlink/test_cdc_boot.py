"""The MN configures its CNs from a .cdc (its own namespace, MN + 2 firmware CNs): the
example network's mnobd.cdc, loaded over the MN console (`pl cdc`), names the CNs (0x1F81),
sets the MN's PReq size per CN (0x1F8B) and holds each CN's concise DCF, which the MN writes
at boot in file order and verifies (0x1020 read back); CN 1 then runs the 4-motor 36-byte
mapping, CN 2 the default one. A DCF entry the CN refuses fails the boot step with the
entry and abort code in the MN's log, and the MN boots the CN again. Run in file order."""
import re
import subprocess

import yaml

from soc.base import REPO
from software.powerlink import cdc, od

from .conftest import CYCLE_US, cn_line, cn_lines, kv, wait_for  # noqa: F401
from .test_pdo import setpoints, state_of

NETWORK = f"{REPO}/software/powerlink/network_example.yaml"


def load(mn, blob):
    out = ""
    for line in cdc.console_lines(blob):
        out = mn.cmd(line, 60)
        assert line == "pl cdc done" or out == "", (line, out)
    return out


def example():
    with open(NETWORK) as f:
        return cdc.network(yaml.safe_load(f))


def test_mn_boots_the_cns_from_the_cdc(plnet):
    mn, cn1, cn2 = plnet.nodes
    assert "NOT_ACTIVE" in cn1.cmd("pl node 1")
    assert "NOT_ACTIVE" in cn2.cmd("pl node 2")
    assert "usage: pl mn" in mn.cmd("pl mn 5000")          # no CN ids and no .cdc
    blob = example()
    out = load(mn, blob)
    dcf1 = cdc.decode(dict(((i, s), d) for i, s, d in cdc.decode(blob))[0x1F22, 1])
    assert f"cdc: loaded, {len(blob)} bytes, cycle {CYCLE_US} us, 2 CNs" in out, out
    assert (f"cdc cn 1: assignment=0x7 dcf_entries={len(dcf1)} preq_limit=36 pres_limit=36 "
            "conf_date=15330 conf_time=43200000") in out, out
    assert "error: cycle 4000 us is not the .cdc's 0x1006 (5000 us)" in mn.cmd("pl mn 4000")
    assert "role: MN" in mn.cmd(f"pl mn {CYCLE_US}")       # the CNs from 0x1F81
    assert set(cn_lines(mn)) == {1, 2}
    for cn in (1, 2):
        wait_for(f"CN {cn} OPERATIONAL", lambda: cn_line(mn, cn).get("state") == "OPERATIONAL",
                 200)
    log = mn.cmd("pl log")
    assert f"CN 1 configured from the .cdc ({len(dcf1) + 2} transfers)" in log, log
    pdo = cn1.cmd("pl pdo")
    assert "rpdo: entries=8 objects=8 bytes=36 limit=36" in pdo, pdo
    assert "tpdo: entries=15 objects=15 bytes=36 limit=36" in pdo, pdo
    assert "= 15330 " in cn1.cmd("pl od 0x1020 1")
    assert f"rpdo: entries=24 objects=24 bytes={od.payload_bytes(od.DEFAULT_RPDO)}" in \
        cn2.cmd("pl pdo")


def test_setpoints_follow_the_configured_mappings(plnet):
    mn, cn1, cn2 = plnet.nodes
    assert mn.cmd("pl set 1 0 3000") == "" and mn.cmd("pl set 2 0 500") == ""
    wait_for("CN 1 motor 2 at 3001", lambda: setpoints(cn1)[2] == 3001, 60)
    sp = setpoints(cn1)
    assert sp == {m: {12: 3000, 2: 3001, 5: 3004, 7: 3006}.get(m, 0) for m in range(1, 13)}, sp
    wait_for("CN 2: all 12 motors", lambda: setpoints(cn2) == {m: 499 + m for m in
                                                                 range(1, 13)}, 60)
    pres = wait_for("CN 1's PRes", lambda: (lambda o: "motor 1: position=3000 " in o and o)(
        mn.cmd("pl motors 1")), 60)
    assert "motor 2: position=3004 " in pres and "motor 3: position=3001 " in pres, pres
    c = kv(cn1.cmd("pl status"))
    assert state_of(cn1) == "OPERATIONAL", c


def test_refused_dcf_entry_fails_the_boot_step(plnet):
    """The MN stops (the CNs count the lost SoCs in 0x1C0B) and starts again with a .cdc
    whose DCF for CN 2 maps a feedback object into the RPDO: the CN aborts that
    write with 0x06040041, the MN logs the step, entry and code and boots it again; CN 1,
    configured from the same file, is OPERATIONAL."""
    mn, cn1, cn2 = plnet.nodes
    mnobd = cdc.decode(example())
    bad = cdc.encode([(0x1600, 0, b"\0"), (0x1600, 1, od.mapping_entry(
        0x6100, 1, 0, 32).to_bytes(8, "little")), (0x1600, 0, b"\x01")])
    blob = cdc.encode([(i, s, bad if (i, s) == (0x1F22, 2) else d) for i, s, d in mnobd])
    mn.cmd("pl stop")
    # the CNs miss the SoCs meanwhile: DS 301's loss-of-SoC counter (0x1C0B/1 CumulativeCnt)
    # counts one per missed cycle before the CN's own rule drops it to PRE_OPERATIONAL_1
    wait_for("CN 1 out of the cycle", lambda: state_of(cn1) == "PRE_OPERATIONAL_1", 60)
    assert int(re.search(r"= (\d+) ", cn1.cmd("pl od 0x1C0B 1")).group(1)) >= 1
    load(mn, blob)
    assert "role: MN" in mn.cmd(f"pl mn {CYCLE_US}")
    wait_for("CN 2 booted again", lambda: int(cn_line(mn, 2).get("retries", 0)) >= 1, 200)
    log = mn.cmd("pl log")
    assert "CN 2 sdo failed: SDO 0x1600/1 abort 0x06040041" in log, log
    assert "pdo: 0x6100/1 is not RPDO-mappable" in cn2.cmd("pl log")
    wait_for("CN 1 OPERATIONAL", lambda: cn_line(mn, 1).get("state") == "OPERATIONAL", 200)
    assert cn_line(mn, 2).get("state") != "OPERATIONAL"


def test_capture_clean(plnet):
    plnet.stop_capture()
    r = subprocess.run(["tshark", "-r", plnet.capture_path, "-Y",
                        "epl && (_ws.malformed || _ws.expert.severity >= warning)"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout == "", r.stdout + r.stderr
