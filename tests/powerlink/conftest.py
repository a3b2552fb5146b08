"""POWERLINK multi-node fixtures: one sim build with Ethernet, then an MN and two CNs as
separate Vsim processes on a bridge inside a private network namespace (sim/powerlink/netns.py).

Timing: the sim runs ~1.9 M cycles/s alone, ~0.5-1 M each with three models on two cores
(~50-100x slower than real time), so the cycle is 5 ms of simulated time (CYCLE_US) and every
wait below is a wall-clock bound.
"""
import os
import re
import time

import pytest

from soc.base import REPO

BUILD = os.path.join(REPO, "build", "pl-sim")
WORK = os.path.join(REPO, "build", "pl-test")
CYCLE_US = 5000


def wait_for(what, fn, timeout, detail=None, interval=1.0):
    """Polls fn() every ``interval`` seconds until it returns a true value; fails naming
    `what` after timeout seconds."""
    deadline = time.time() + timeout
    last = None
    while time.time() < deadline:
        last = fn()
        if last:
            return last
        time.sleep(interval)
    pytest.fail(f"timeout ({timeout} s) waiting for {what}; last: {last!r} "
                f"{detail() if detail else ''}")


def kv(text):
    """key=value pairs of a console output."""
    return {k: v for k, v in re.findall(r"(\w+)=(\S+)", text)}


def cn_lines(mn):
    """{node id: key=value pairs} of every CN line of one `pl nodes` (one console command:
    each one holds the MN firmware up for a few cycles)."""
    return {int(k): kv(v) for k, v in re.findall(r"^cn (\d+): (.*)$", mn.cmd("pl nodes"), re.M)}


def cn_line(mn, cn):
    return cn_lines(mn).get(cn, {})


@pytest.fixture(scope="module")
def plnet(pl_build, request):
    """Namespace + 3 nodes (node0 = MN machine, node1/node2 = CN 1/2), capture running; a
    work folder per test module (modules may run at the same time in `make test`)."""
    from sim.powerlink.netns import PlNet
    work = os.path.join(WORK, request.module.__name__.rsplit(".", 1)[-1])
    with PlNet(pl_build, work, 3) as net:
        net.start_capture(os.path.join(work, "capture.pcap"))
        for n in net.nodes:
            n.start()
        yield net
