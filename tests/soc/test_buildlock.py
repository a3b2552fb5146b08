"""The two processes of `make test` share builds: one build per run, one builder at a time, a
private run folder per model run (sim/buildlock.py, targets/sim.py run_folder)."""
import os
import subprocess
import sys

from soc.base import REPO

# a process of "the run": builds ``folder`` once per run, logging start/end times of build()
CHILD = r"""
import os, sys, time
from sim.buildlock import once_per_run
folder, log = sys.argv[1], sys.argv[2]
def build():
    with open(log, "a") as f:
        f.write(f"start {os.getpid()} {time.time()}\n")
    time.sleep(1.0)
    with open(log, "a") as f:
        f.write(f"end {os.getpid()} {time.time()}\n")
once_per_run(folder, build)
with open(log, "a") as f:
    f.write(f"done {os.getpid()} {time.time()}\n")
"""


def _run_two(tmp_path, run_ids, name="log"):
    log = tmp_path / name
    env = dict(os.environ, PYTHONPATH=REPO)
    procs = []
    for uid in run_ids:
        e = dict(env, PYTEST_XDIST_TESTRUNUID=uid)
        procs.append(subprocess.Popen([sys.executable, "-c", CHILD, str(tmp_path / "model"),
                                       str(log)], env=e))
    assert [p.wait(60) for p in procs] == [0, 0]
    return [ln.split() for ln in log.read_text().splitlines()]


def test_one_build_per_run_and_the_other_process_waits_for_it(tmp_path):
    ev = _run_two(tmp_path, ["run-a", "run-a"])
    assert [e[0] for e in ev].count("start") == 1, ev
    end = float(next(e[2] for e in ev if e[0] == "end"))
    dones = [float(e[2]) for e in ev if e[0] == "done"]
    assert len(dones) == 2 and min(dones) >= end, ev     # nobody used it before it was built


def test_a_new_run_builds_again_one_builder_at_a_time(tmp_path):
    _run_two(tmp_path, ["run-a", "run-a"])
    ev = _run_two(tmp_path, ["run-b", "run-c"], "log2")    # two runs: two builds
    starts = [float(e[2]) for e in ev if e[0] == "start"]
    ends = [float(e[2]) for e in ev if e[0] == "end"]
    assert len(starts) == 2 and len(ends) == 2, ev
    assert max(starts) >= min(ends), ev                     # never two builds at once


def test_run_folder_is_private(tmp_path):
    from targets.sim import run_folder
    gw = tmp_path / "gw"
    (gw / "obj_dir").mkdir(parents=True)
    (gw / "rom.init").write_text("rom")
    (gw / "sim_config.js").write_text("shared")
    a = run_folder(str(gw), str(tmp_path / "a"), "config a")
    b = run_folder(str(gw), str(tmp_path / "b"), "config b")
    assert open(os.path.join(a, "sim_config.js")).read() == "config a"
    assert open(os.path.join(b, "sim_config.js")).read() == "config b"
    assert (gw / "sim_config.js").read_text() == "shared"    # the build's own is untouched
    assert os.path.islink(os.path.join(a, "rom.init"))
    assert open(os.path.join(a, "rom.init")).read() == "rom"
    assert run_folder(str(gw), None, "in place") == str(gw)
    assert (gw / "sim_config.js").read_text() == "in place"
