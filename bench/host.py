"""PC-side benchmark against the behavioural MN model: prints ``BENCH <name> <value> <unit>``.

The model (software/host/mnmodel.py, 5 CNs x 12 motors, 1 ms cycle) runs in its own process
on 127.0.0.1, so these are the *library's and the model's* numbers on this machine, not the
MN's: the issue's ``host.motors_at_1khz`` and ``host.roundtrip_us`` are measured against the
MN sim.

- ``host.model_roundtrip_us`` (median) / ``host.model_roundtrip_p99_us``: a command with a new
  setpoint leaves -> the first feedback datagram acknowledging it (its seq) arrives. The model
  applies commands at its next cycle, so ~half a cycle plus two loopback hops is the floor.
- ``host.model_closed_loop_hz``: 60-motor commands per second when the program answers every
  feedback datagram with one (the shape of a 1 kHz controller);
  ``host.model_feedback_hz``: feedback datagrams per second received meanwhile;
  ``host.model_feedback_loss_pct``: cycles missing in the received feedback.
- ``host.model_set60_us``: library cost of one 60-motor ``set_many`` (check, pack, send).

Usage: .venv/bin/python bench/host.py [--seconds 5] [--roundtrips 500] [--smoke]
"""
from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from software.host.protocol import seq_newer  # noqa: E402 (after the path)


def start_model():
    p = subprocess.Popen([sys.executable, "-m", "software.host", "model", "--port", "0"],
                         cwd=ROOT, stdout=subprocess.PIPE, text=True)
    m = re.search(r"on 127\.0\.0\.1:(\d+)", p.stdout.readline())
    if not m:
        p.kill()
        raise SystemExit("error: the MN model did not start")
    return p, int(m[1])


def roundtrips(c, n):
    out = []
    for k in range(n):
        t0 = time.perf_counter()
        seq = c.set(1, 0, "position", k)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            s = c.recv(1.0)
            if s is None:
                break
            ack = s.feedback.seq_ack          # the keep-alive thread's seq may pass ours
            if ack == seq or seq_newer(ack, seq):
                out.append((time.perf_counter() - t0) * 1e6)
                break
    return out


def closed_loop(c, seconds, targets):
    sent = got = 0
    cycles = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        s = c.recv(0.5)
        if s is None:
            break
        got += 1
        cycles.append(s.feedback.cycle)
        c.set_many([(n, m, 0, (got + m) % 1000) for n, m in targets])
        sent += 1
    span = cycles[-1] - cycles[0] + 1 if cycles else 0
    loss = 100.0 * (1 - len(set(cycles)) / span) if span else float("nan")
    return sent / seconds, got / seconds, loss


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=5.0,
                   help="closed-loop measuring time (default 5)")
    p.add_argument("--roundtrips", type=int, default=500, help="round trips timed (default 500)")
    p.add_argument("--smoke", action="store_true", help="quick run (1 s, 50 round trips)")
    a = p.parse_args()
    secs, n_rt = (1.0, 50) if a.smoke else (a.seconds, a.roundtrips)
    from software.host.client import Client
    targets = [(n, m) for n in range(1, 6) for m in range(12)]
    proc, port = start_model()
    try:
        with Client("127.0.0.1", port) as c:
            c.wait_ack(c.keepalive(), 5.0)
            c.start_keepalive()
            rt = sorted(roundtrips(c, n_rt))
            rate, fb_hz, loss = closed_loop(c, secs, targets)
            t0 = time.perf_counter()
            k = 2000 if not a.smoke else 200
            for i in range(k):
                c.set_many([(n, m, 0, i) for n, m in targets])
            set_us = (time.perf_counter() - t0) / k * 1e6
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    if not rt:
        print("error: no round trip completed", file=sys.stderr)
        return 1
    print(f"BENCH host.model_roundtrip_us {statistics.median(rt):.0f} us")
    print(f"BENCH host.model_roundtrip_p99_us {rt[min(len(rt) - 1, int(len(rt) * 0.99))]:.0f} us")
    print(f"BENCH host.model_closed_loop_hz {rate:.0f} Hz")
    print(f"BENCH host.model_feedback_hz {fb_hz:.0f} Hz")
    print(f"BENCH host.model_feedback_loss_pct {loss:.2f} %")
    print(f"BENCH host.model_set60_us {set_us:.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
