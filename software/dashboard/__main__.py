"""``python -m software.dashboard --source KIND ...``: serve the dashboard (docs/dashboard.md).

User errors print one ``error: ...`` line and exit 2; Ctrl-C stops the server.
"""
from __future__ import annotations

import argparse
import sys
import time

from software.darkroom.data import DEFAULT_REC
from software.darkroom.errors import DarkRoomError

SOURCES = ("recording", "drec", "sim", "live")


class _Help(argparse.HelpFormatter):
    """Show a default only where there is one."""

    def _get_help_string(self, action):
        h = action.help or ""
        if action.default not in (None, False, argparse.SUPPRESS) and "default" not in h:
            h += " (default: %(default)s)"
        return h


def _port(s):
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {s!r}") from None
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"must be in 0..65535, got {v}")
    return v


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"error: {self.prog}: {message}\n")


def _hostport(s):
    host, _, port = s.rpartition(":")
    try:
        return host or "127.0.0.1", int(port)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {s!r}") from None


def build_parser():
    p = _Parser(prog="python -m software.dashboard",
                description="DarkRoom + MyoControl dashboard in the browser (docs/dashboard.md)",
                formatter_class=_Help)
    p.add_argument("--source", choices=SOURCES, default="recording",
                   help="recording: a libsurvive .rec.gz (+ .rec.json); drec: a .drec file; "
                        "sim: the host simulator; live: UDP words + OOTX UART (LiveSession)")
    p.add_argument("--file", help="recording / drec: the file (default for recording: the shared "
                                  f"recording {DEFAULT_REC.name})")
    p.add_argument("--json", help="recording: libsurvive .rec.json (default: beside it)")
    p.add_argument("--objects", help="drec / sim / live: object config (.json/.yaml); live needs it")
    p.add_argument("--stations", help="drec: stations file (default: the .drec header's)")
    p.add_argument("--motion", choices=("wander", "circle"), default="wander", help="sim: trajectory")
    p.add_argument("--udp", type=_hostport, default="127.0.0.1:5005", metavar="HOST:PORT",
                   help="live: where the words arrive")
    p.add_argument("--ootx", metavar="URL", help="live: OOTX UART bridge, a pyserial URL "
                                                  "(make sim: socket://127.0.0.1:2346)")
    p.add_argument("--console", metavar="URL", help="motor source: a SoC console, e.g. "
                                                     "socket://127.0.0.1:2345 (python -m soc sim)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (loopback only unless "
                                                       "--allow-remote)")
    p.add_argument("--allow-remote", action="store_true",
                   help="allow a non-loopback --host (the page has no authentication)")
    p.add_argument("--port", type=_port, default=8050, help="HTTP port (0: any free port)")
    p.add_argument("--record-dir", default="build/dashboard", help="where the record button writes")
    p.add_argument("--duration", type=float, default=0, help="stop after this many s; 0: until Ctrl-C")
    return p


def make_source(args):
    from . import sources
    if args.source == "recording":
        return sources.RecordingSource(args.file or DEFAULT_REC, args.json)
    if args.source == "drec":
        if not args.file:
            raise DarkRoomError("--source drec needs --file FILE.drec")
        return sources.DrecSource(args.file, args.objects, args.stations)
    if args.source == "sim":
        return sources.SimSource(args.motion, args.objects)
    if not args.objects:
        raise DarkRoomError("--source live needs --objects (the tracked object's sensor layout)")
    return sources.LiveSource(args.objects, args.udp, args.ootx)


def main(argv=None):
    args = build_parser().parse_args(argv)
    from .server import Dashboard, is_loopback
    src = dash = None
    try:
        if not is_loopback(args.host) and not args.allow_remote:
            raise DarkRoomError(f"--host {args.host}: not a loopback address; the dashboard has no "
                                f"authentication (pass --allow-remote to serve it there anyway)")
        src = make_source(args)
        motors = None
        if args.console:
            from soc.console import ConsoleError

            from .motors import MotorConsole
            try:
                motors = MotorConsole(args.console)
            except ConsoleError as e:
                raise DarkRoomError(f"--console {args.console}: {e}") from None
        dash = Dashboard(src.bus, src, motors, host=args.host, port=args.port,
                         allow_remote=args.allow_remote, record_dir=args.record_dir).start()
        src.start()
        print(f"dashboard: {dash.url}  (source: {src.name}; Ctrl-C stops)", flush=True)
        end = time.monotonic() + args.duration if args.duration > 0 else None
        while end is None or time.monotonic() < end:
            time.sleep(0.2)
        return 0
    except KeyboardInterrupt:
        return 0
    except (DarkRoomError, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except Exception as e:   # a bug, but still one line
        print(f"error: internal error {type(e).__name__}: {e}", file=sys.stderr)
        return 3
    finally:
        if dash is not None:
            dash.stop()
        if src is not None:
            src.stop()


if __name__ == "__main__":
    sys.exit(main())
