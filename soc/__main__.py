"""``python -m soc``: build the Roboy SoC for the DE10-Nano or run it in Verilator.

  python -m soc build --target de10nano [--estimate] [--powerlink cn|mn [--host-port]]
                                                       Quartus project + firmware
  python -m soc build --target sim                     Verilator model + firmware
  python -m soc sim [--prebuilt] [--port 2345]         run the simulation, console on TCP
  python -m soc demo                                   build, boot and script a console session
  python -m soc plnet [--cns 5] [--prebuilt]           MN + CN SoCs + hub in one Verilator model
  python -m soc estimate                               Yosys resource estimate of a de10nano build
"""
import argparse
import os
import shutil
import subprocess
import sys
import time

from soc.base import REPO
from soc.pins import PinError, plan_pins

TARGETS = ("de10nano", "sim")
DEFAULT_BAUD = 115200


def _range(lo, hi, what):
    def parse(text):
        try:
            v = int(text, 0)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be an integer, not {text!r}")
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{what} must be in {lo}..{hi}, not {v}")
        return v
    return parse


def _float_range(lo, hi, what):
    def parse(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be a number, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{what} must be in {lo}..{hi}, got {text}")
        return v
    return parse


def _port(text):
    return _range(1024, 65535, "--port")(text)


def _default_out(target):
    return os.path.join(REPO, "build", target)


def _make_out(out):
    """Create the build folder (after every option is validated, so a refused build leaves
    nothing behind); a folder that cannot be made or written is one error line."""
    if os.path.exists(out) and not os.path.isdir(out):
        sys.exit(f"error: --out {out}: exists and is not a folder")
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as e:
        sys.exit(f"error: --out {out}: cannot create the build folder ({e.strerror})")
    if not os.access(out, os.W_OK | os.X_OK):
        sys.exit(f"error: --out {out}: the build folder is not writable")


# MyoControl defaults: the thesis' 6 boards on one bus on the board; 2 virtual boards in the
# sim (each virtual board is a gateware plant model, slowing the simulation).
DEFAULT_BUSES = {"de10nano": (1, 6), "sim": (1, 2)}
# Lighthouse sensors: 16 header inputs on the board; 8 sensors lit by the virtual lighthouse
# pair in the sim (the `make sim` scene's object: one model for `sim`, `demo` and the tests).
DEFAULT_SENSORS = {"de10nano": 16, "sim": 8}


def _buses(args, target):
    buses, boards = DEFAULT_BUSES[target]
    return (buses if args.spi_buses is None else args.spi_buses,
            boards if args.boards_per_bus is None else args.boards_per_bus)


def _sensors(args, target):
    return DEFAULT_SENSORS[target] if args.sensors is None else args.sensors


def cmd_build(args):
    out = args.out or _default_out(args.target)
    args.spi_buses, args.boards_per_bus = _buses(args, args.target)
    args.sensors = _sensors(args, args.target)
    if args.target == "de10nano":
        if args.host_port and args.powerlink != "mn":
            sys.exit("error: --host-port is the POWERLINK MN's second Ethernet port (to the PC): "
                     "it needs --powerlink mn" + (f", not {args.powerlink}" if args.powerlink else ""))
        if args.powerlink:
            args.ethernet = True        # the assists sit between the RMII PHY and LiteEth
        # Checked first: synthesis is the last step, after minutes of generation.
        if args.quartus and shutil.which("quartus_sh") is None:
            sys.exit("error: --quartus: quartus_sh is not on PATH (install Quartus Prime Lite "
                     "or build without --quartus and synthesise the project elsewhere)")
        try:
            plan = plan_pins(spi_buses=args.spi_buses, boards_per_bus=args.boards_per_bus,
                             sensors=args.sensors, ethernet=args.ethernet,
                             esp_bridge=args.esp_bridge, overrides=args.pin,
                             host_ethernet=args.host_port)
        except PinError as e:
            sys.exit(f"error: {e}")
        for line in plan.move_report():
            print(f"[pins] {line}")
        _make_out(out)
        from targets import de10nano
        try:
            de10nano.build(out, plan, uart_baudrate=args.baud or DEFAULT_BAUD,
                           run_quartus=args.quartus, powerlink=args.powerlink)
        except ValueError as e:       # e.g. more CSRs than a CSR page holds
            sys.exit(f"error: {e}")
        print(f"[de10nano] wrote {out}/gateware/terasic_de10nano.{{qsf,sdc,v}}, {out}/csr.json, "
              f"{out}/csr.csv, {out}/docs/registers.md, {out}/pinout.md, "
              f"{out}/software/firmware/firmware.bin")
        if args.estimate:
            from soc.estimate import estimate, format_report
            print(format_report(estimate(os.path.join(out, "gateware"), de10nano.BUILD_NAME)))
    else:
        if args.pin or args.esp_bridge:
            sys.exit("error: --pin/--esp-bridge place DE10-Nano header pins; the sim target "
                     "has no board I/O")
        if args.powerlink or args.host_port:
            sys.exit(f"error: {'--powerlink' if args.powerlink else '--host-port'} is for "
                     "--target de10nano; the cycle-accurate POWERLINK simulation (MN + CNs with "
                     "their assists, the MN's host port on a TAP) is `python -m soc plnet`")
        if args.estimate:
            sys.exit("error: --estimate needs --target de10nano")
        if args.quartus is not None:
            sys.exit("error: --quartus/--no-quartus are for --target de10nano")
        if args.baud is not None:
            # The sim's UART is LiteX's serial2tcp: bytes, no bit timing to set.
            sys.exit("error: --baud sets the DE10-Nano's console UART; the sim's console is a "
                     "TCP socket without a baud rate")
        _sim_build(out, args)


TRACE_HELP = ("compile VCD tracing into the model (off by default: twice the compile time, "
              "~25 %% slower; writes gateware/sim.vcd for the whole run)")


def _sim_build(out, args):
    from targets import sim
    buses, boards = _buses(args, "sim")
    _make_out(out)
    try:
        sim.build(out, ethernet=args.ethernet, spi_buses=buses, boards_per_bus=boards,
                  sensors=_sensors(args, "sim"), trace=getattr(args, "trace", False))
    except (ValueError, RuntimeError) as e:   # too many CSRs for a page; Verilator failed
        sys.exit(f"error: {e}")


def _wait(p):
    """Waits for the sim process; Ctrl-C stops it."""
    try:
        sys.exit(p.wait())
    except KeyboardInterrupt:
        p.terminate()
        p.wait()


def cmd_sim(args):
    from targets import sim
    out = args.out or _default_out("sim")
    if not args.prebuilt:
        _sim_build(out, args)
    elif not os.path.exists(os.path.join(out, "gateware", "obj_dir", "Vsim")):
        sys.exit(f"error: --prebuilt: no Verilator model in {out}/gateware/obj_dir; "
                 f"run `python -m soc sim` once without --prebuilt")
    print(f"[sim] starting; console: litex_term socket://127.0.0.1:{args.port}  (Ctrl-C stops)")
    p = sim.run(out, uart_port=args.port, max_cycles=args.max_cycles)
    _wait(p)


def cmd_demo(args):
    """The whole system in one run (sim/system.py): light -> gateware -> ESP/UDP + OOTX/UART ->
    live host tracker, console -> motor; summary and plots at the end."""
    from sim.system import SystemError_, run_system
    from software.darkroom.errors import DarkRoomError
    out = args.out or _default_out("sim-demo")
    try:
        summ = run_system(out, args.scene, duration=args.duration, sensors=args.sensors,
                          boards=args.boards, results=args.results, port=args.port,
                          esp_port=args.esp_port, ootx_port=args.ootx_port,
                          interactive=args.interactive, prebuilt=args.prebuilt,
                          dashboard=args.dashboard)
    except (SystemError_, DarkRoomError, ValueError, RuntimeError) as e:
        sys.exit(f"error: {e}")
    if summ["poses"] == 0:
        sys.exit("error: the tracker published no pose (see the summary above)")


def cmd_plnet(args):
    from targets import plnet
    out = args.out or _default_out("plnet")
    feat = os.path.join(out, "roboy_build.json")
    if args.prebuilt:
        if not os.path.exists(os.path.join(out, "gateware", "obj_dir", "Vsim")):
            sys.exit(f"error: --prebuilt: no plnet model in {out}/gateware/obj_dir; "
                     f"run `python -m soc plnet` once without --prebuilt")
    else:
        _make_out(out)
        try:
            plnet.build(out, n_cns=args.cns, port=args.port, trace=args.trace)
        except ValueError as e:
            sys.exit(f"error: {e}")
    import json
    n = json.load(open(feat))["n_cns"]
    print(f"[plnet] starting {n} CNs + MN; consoles: MN litex_term socket://127.0.0.1:"
          f"{args.port}, CN k on port {args.port}+k; frames: {out}/gateware/capture.pcap")
    print(f"[plnet] e.g. on the MN: pl mn 1000 -r 1000 {' '.join(map(str, range(1, n + 1)))}")
    p = plnet.run(out, port=args.port, max_cycles=args.max_cycles)
    _wait(p)


def cmd_estimate(args):
    from soc.estimate import estimate, format_report
    from targets.de10nano import BUILD_NAME
    out = args.out or _default_out("de10nano")
    try:
        print(format_report(estimate(os.path.join(out, "gateware"), BUILD_NAME)))
    except FileNotFoundError as e:
        sys.exit(f"error: {e}")


def _myo_args(p, sim_only=False):
    p.add_argument("--spi-buses", type=_range(0, 8, "--spi-buses"), default=None,
                   help="MyoControl SPI buses, 0..8 (default: 1); in the sim each bus has "
                        "virtual motor boards")
    p.add_argument("--boards-per-bus", type=_range(1, 16, "--boards-per-bus"), default=None,
                   help="motor boards (slave selects) per bus, 1..16 (default: de10nano 6, sim 2)")
    p.add_argument("--sensors", type=_range(0, 64, "--sensors"), default=None,
                   help="lighthouse sensor decoders, 0..64 (default: de10nano 16 header inputs, "
                        "sim 8 lit by the virtual lighthouse pair)")
    if sim_only:
        p.add_argument("--ethernet", action="store_true", help="LiteEth MAC on a TAP device "
                       "(run only inside a network namespace)")


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m soc", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)

    b = sub.add_parser("build", help="generate gateware + firmware for a target")
    b.add_argument("--target", required=True, choices=TARGETS, help="de10nano or sim")
    b.add_argument("--out", help="build folder (default build/<target>)")
    _myo_args(b)
    b.add_argument("--ethernet", action="store_true",
                   help="LiteEth MAC: de10nano RMII PHY on GPIO_1[0..9]; sim: TAP device")
    b.add_argument("--powerlink", choices=("cn", "mn"), default=None,
                   help="de10nano: POWERLINK real time in gateware (implies --ethernet): cn = "
                        "PRes auto-response + PDO mapping to MyoControl, node id from switches "
                        "SW3..SW0; mn = the isochronous engine (SoC/PReq/PRes/SoA); "
                        "default: none (firmware POWERLINK on LiteEth)")
    b.add_argument("--host-port", action="store_true",
                   help="de10nano with --powerlink mn: the MN's host port to the PC (docs/host.md: "
                        "UDP/IP, Etherbone, motor service) on a second RMII PHY on "
                        "GPIO_1[10..19] (default: off)")
    b.add_argument("--esp-bridge", action="store_true", help="ESP8266 SPI bridge pins")
    b.add_argument("--pin", action="append", default=[], metavar="SIGNAL=HEADER:INDEX",
                   help="place a signal on a header pin, e.g. myo0_sck=gpio0:5 (repeatable)")
    b.add_argument("--baud", type=_range(9600, 3_000_000, "--baud"), default=None,
                   help=f"console UART baud rate, 9600..3000000 (de10nano only; default "
                        f"{DEFAULT_BAUD})")
    b.add_argument("--estimate", action="store_true",
                   help="after generating, estimate LUTs/FFs/M10K/DSP with Yosys")
    q = b.add_mutually_exclusive_group()
    q.add_argument("--quartus", dest="quartus", action="store_true", default=None,
                   help="run Quartus (fails if quartus_sh is not on PATH)")
    q.add_argument("--no-quartus", dest="quartus", action="store_false",
                   help="stop before synthesis even if Quartus is installed")
    b.set_defaults(fn=cmd_build)

    s = sub.add_parser("sim", help="build (or reuse) and run the Verilator simulation")
    s.add_argument("--out", help="build folder (default build/sim)")
    s.add_argument("--port", type=_port, default=2345, help="console TCP port on 127.0.0.1")
    s.add_argument("--prebuilt", action="store_true", help="run the existing build as it is")
    _myo_args(s, sim_only=True)
    s.add_argument("--trace", action="store_true", help=TRACE_HELP)
    s.add_argument("--max-cycles", type=_range(0, 2**63, "--max-cycles"), default=0,
                   help="stop after this many sys-clock cycles (0 = run until Ctrl-C)")
    s.set_defaults(fn=cmd_sim)

    from sim.scene import DEFAULT_SCENE
    d = sub.add_parser("demo", help="the whole system (make sim): virtual lighthouses and motor "
                       "boards, the gateware's ESP/UDP and OOTX/UART streams, the live host "
                       "tracker, a motor step; summary + plots")
    d.add_argument("--scene", default=str(DEFAULT_SCENE),
                   help="scene file: stations, OOTX data, object, trajectory (default: "
                   "sim/scenes/default.yaml; copy it to edit)")
    d.add_argument("--duration", type=_float_range(0.1, 3600, "--duration"), default=None,
                   help="simulated seconds (default: the scene's duration_s)")
    d.add_argument("--sensors", type=_range(4, 64, "--sensors"), default=None,
                   help="replace the scene's object by N sensors on a 10 cm hemisphere")
    d.add_argument("--boards", type=_range(1, 16, "--boards"), default=2,
                   help="virtual motor boards on the SPI bus (default 2)")
    d.add_argument("--out", help="build folder (default build/sim-demo)")
    d.add_argument("--results", help="summary, plots and logs (default <out>/demo)")
    d.add_argument("--port", type=_port, default=2345, help="console TCP port on 127.0.0.1 (default 2345)")
    d.add_argument("--esp-port", type=_port, default=5005,
                   help="UDP port on 127.0.0.1 the virtual ESP8266 sends to (default 5005)")
    d.add_argument("--ootx-port", type=_port, default=2346,
                   help="TCP port on 127.0.0.1 of the OOTX UART bridge (default 2346)")
    d.add_argument("--dashboard", type=_port, default=None, metavar="PORT",
                   help="serve the browser dashboard of this run on http://127.0.0.1:PORT "
                        "(docs/dashboard.md; default: none)")
    d.add_argument("--interactive", action="store_true",
                   help="leave the console to litex_term; track until Ctrl-C (light loops)")
    d.add_argument("--prebuilt", action="store_true", help="reuse the existing build as it is")
    d.set_defaults(fn=cmd_demo)

    n = sub.add_parser("plnet", help="build (or reuse) and run the cycle-accurate POWERLINK "
                       "network: MN + N CN SoCs and a hub in one Verilator model")
    n.add_argument("--out", help="build folder (default build/plnet)")
    n.add_argument("--cns", type=_range(1, 8, "--cns"), default=5, help="number of CNs (1..8)")
    n.add_argument("--port", type=_port, default=2400,
                   help="MN console TCP port on 127.0.0.1 (CN k: port + k)")
    n.add_argument("--prebuilt", action="store_true", help="run the existing build as it is")
    n.add_argument("--trace", action="store_true", help=TRACE_HELP)
    n.add_argument("--max-cycles", type=_range(0, 2**63, "--max-cycles"), default=0,
                   help="stop after this many sys-clock cycles (0 = run until Ctrl-C)")
    n.set_defaults(fn=cmd_plnet)

    e = sub.add_parser("estimate", help="Yosys resource estimate of an existing de10nano build")
    e.add_argument("--out", help="build folder (default build/de10nano)")
    e.set_defaults(fn=cmd_estimate)

    args = p.parse_args(argv)
    try:
        args.fn(args)
    except KeyboardInterrupt:
        sys.exit("error: interrupted")
    except subprocess.CalledProcessError as e:   # a compiler/Verilator/Quartus step
        sys.exit(f"error: {' '.join(map(str, e.cmd))} failed with exit code {e.returncode}")
    except OSError as e:          # the file system (disk full, a file removed under us)
        sys.exit(f"error: {e.filename or ''}: {e.strerror or e}")


if __name__ == "__main__":
    main()
