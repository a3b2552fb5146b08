"""Every bench script runs in `make test` as a quick smoke (`--smoke`: small sizes), so a
bench can never break unseen: it must exit 0, print only well-formed BENCH lines (at least
one), and never a traceback; `--help` documents its options."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCHES = sorted(p.name for p in (ROOT / "bench").glob("*.py"))
NEEDS_ROOT = {"hostport.py"}       # makes its own network namespace (and TAP) for the MN sim
REUSES = {"system.py": "sim_build", "soc.py": "sim_build", "powerlink.py": "pl_build",
          "plnet.py": "plnet_build", "hostport.py": "plnet_build"}   # tests/conftest.py
LINE = re.compile(r"^BENCH (\S+) (-?\d+(\.\d+)?([eE][-+]?\d+)?|nan|inf) (\S+)$")


def run(script, *args, timeout):
    return subprocess.run([sys.executable, str(ROOT / "bench" / script), *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})


def test_every_bench_is_covered():
    assert len(BENCHES) >= 7, BENCHES


@pytest.mark.parametrize("script", BENCHES)
def test_help(script):
    r = run(script, "--help", timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "--smoke" in r.stdout


@pytest.mark.slow
@pytest.mark.parametrize("script", BENCHES)
def test_smoke(script, request):
    if script in NEEDS_ROOT and os.geteuid() != 0:
        pytest.skip(f"bench/{script} needs root (network namespace)")
    if script in REUSES:       # built by the run's fixture first: the smoke reuses it as it is
        request.getfixturevalue(REUSES[script])
    r = run(script, "--smoke", timeout=1800)
    assert "Traceback" not in r.stderr, r.stderr[-3000:]
    assert r.returncode == 0, f"exit {r.returncode}:\n{r.stderr[-3000:]}"
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("BENCH")]
    assert lines, f"no BENCH line:\n{r.stdout[-2000:]}"
    bad = [ln for ln in lines if not LINE.match(ln)]
    assert not bad, bad
    assert "BENCH-FAIL" not in r.stderr, r.stderr[-3000:]
