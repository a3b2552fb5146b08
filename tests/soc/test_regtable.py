"""gen_regtable.py: runs of numbered registers at consecutive addresses become one row
(count), and expanding the rows gives back exactly the csr.json registers, in address order
(the `regs` command prints the same names as before)."""
import importlib.util
import json
import re
from pathlib import Path

GEN = Path(__file__).resolve().parents[2] / "software" / "firmware" / "gen_regtable.py"


def _gen():
    spec = importlib.util.spec_from_file_location("gen_regtable", GEN)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def expand(text):
    out = []
    for m in re.finditer(r'\{"([^"]+)", 0x([0-9a-f]+), (\d+), (\d), (\d+)\}', text):
        name, addr, words, ro, count = m.group(1), int(m.group(2), 16), *map(int, m.groups()[2:])
        out += [(f"{name}{k}", addr + 4 * words * k, words, ro) for k in range(count)] \
            if count else [(name, addr, words, ro)]
    return out


def test_runs_collapse_and_expand_back(tmp_path):
    regs = {}
    addr = 0xF0000000
    for name, words in [("ctrl_reset", 1), ("x_feedback0_w0", 1), ("x_feedback0_w1", 1),
                        ("x_feedback0_w2", 1), ("x_feedback1_w0", 1), ("x_feedback1_w1", 1),
                        ("myo_setpoint0", 1), ("myo_setpoint1", 1), ("myo_ts", 2),
                        ("lone1", 1), ("gap0", 1)]:
        regs[name] = {"addr": addr, "size": words, "type": "ro" if "feedback" in name else "rw"}
        addr += 4 * words
    regs["gap1"] = {"addr": addr + 8, "size": 1, "type": "rw"}       # not consecutive
    src, dst = tmp_path / "csr.json", tmp_path / "regtable.h"
    src.write_text(json.dumps({"csr_registers": regs}))
    _gen().main(str(src), str(dst))
    text = dst.read_text()
    want = [(n, r["addr"], r["size"], int(r["type"] == "ro"))
            for n, r in sorted(regs.items(), key=lambda kv: kv[1]["addr"])]
    assert expand(text) == want
    assert '{"x_feedback0_w", 0xf0000004, 1, 1, 3}' in text
    assert '{"lone1", ' in text and '{"gap", ' in text and '{"gap1", ' in text
    assert int(re.search(r"REGTABLE_LEN (\d+)", text).group(1)) == 8
