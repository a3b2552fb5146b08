"""Whole-system benchmark (`make sim`, sim/system.py): the default scene end to end.

Prints `BENCH sim.e2e_pose_rmse_mm` (live poses against the scene while tracking, decoded
calibration; the issue's aim is <= 2 mm), `BENCH sim.e2e_pose_max_mm`,
`BENCH sim.e2e_light_to_pose_ms` (simulated time from the sweeps a pose uses to the datagram
after which it was published, mean), `BENCH sim.e2e_wall_s` (the run after the build) and
`BENCH sim.e2e_cycles_per_s`. A failure prints `BENCH-FAIL <case>: <reason>` on stderr.

--smoke: 0.3 s of light on the test suite's sim model (build/test-sim, built if missing):
datagrams must arrive and decode (no pose yet: the OOTX frames need 3 s), figures tagged
[smoke]."""
import argparse
import os
import socket
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from soc.base import REPO, SYS_CLK_HZ  # noqa: E402

OUT = os.path.join(REPO, "build", "sim-demo")            # `make sim`'s build
SMOKE_OUT = os.path.join(REPO, "build", "test-sim")      # tests/soc/conftest.py SIM_OUT
SMOKE_S = 0.3


def bench(name, value, unit):
    print(f"BENCH {name} {value} {unit}", flush=True)


def free_port(kind=socket.SOCK_STREAM):
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def quiet(*a, **k):
    pass


def run(out, duration, smoke):
    from sim.scene import DEFAULT_SCENE
    from sim.system import run_system
    from targets import sim
    tag = "[smoke]" if smoke else ""
    have = os.path.exists(os.path.join(out, "gateware", "obj_dir", "Vsim"))
    if not have or not smoke:    # the full bench builds (cached by hash) like `make sim`
        sim.build(out, spi_buses=1, boards_per_bus=2, sensors=8, log=quiet)
    t0 = time.time()
    s = run_system(out, DEFAULT_SCENE, duration=duration, results=os.path.join(out, "bench-e2e"),
                   port=free_port(), esp_port=free_port(socket.SOCK_DGRAM), ootx_port=free_port(),
                   prebuilt=True, log=quiet)
    wall = time.time() - t0
    words = s["words"].get("words_ok", 0)
    if words == 0:
        raise RuntimeError(f"no result word decoded from the virtual ESP8266: {s['udp']} {s['words']}")
    bench(f"sim.e2e_wall_s{tag}", f"{wall:.1f}", "s")
    bench(f"sim.e2e_cycles_per_s{tag}", f"{s['duration_s'] * SYS_CLK_HZ / wall:.0f}", "cycles/s")
    bench(f"sim.e2e_words{tag}", words, "words")
    if smoke:
        return
    if s["pose_rmse_mm"] is None:
        raise RuntimeError(f"no pose published; session events {s['events']}")
    bench("sim.e2e_pose_rmse_mm", f"{s['pose_rmse_mm']:.3f}", "mm")
    bench("sim.e2e_pose_max_mm", f"{s['pose_max_mm']:.3f}", "mm")
    bench("sim.e2e_light_to_pose_ms", f"{s['light_to_pose_ms_mean']:.2f}", "ms")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--smoke", action="store_true",
                   help=f"{SMOKE_S} s of light on the test suite's model (~1-2 min once built)")
    args = p.parse_args(argv)
    try:
        if args.smoke:
            run(SMOKE_OUT, SMOKE_S, True)
        else:
            run(OUT, None, False)
    except KeyboardInterrupt:
        sys.exit("BENCH-FAIL interrupted")
    except Exception as e:       # one line, never a traceback
        print(f"BENCH-FAIL sim.e2e: {type(e).__name__}: {' '.join(str(e).split())[:300]}",
              file=sys.stderr, flush=True)
        sys.exit(1)


if __name__ == "__main__":
    main()
