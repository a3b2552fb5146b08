"""Fast firmware iteration for a built sim tree: `make` the firmware and rewrite sim_rom.init.

The SoC sizes its ROM to the firmware image (soc/base.py, auto_size), so a full
`python -m soc build` recompiles Verilator whenever the image size changes. While the new image
fits the ROM the model was built with, this rewrites only the ROM's .init file (read by Vsim at
start). Usage: python -m sim.powerlink.fwupdate build/pl-sim
"""
import os
import struct
import subprocess
import sys


def update(out_dir):
    fwdir = os.path.join(out_dir, "software", "firmware")
    r = subprocess.run(["make", "-C", fwdir, "-f", os.path.join(os.path.dirname(__file__),
                        "..", "..", "software", "firmware", "Makefile")],
                       capture_output=True, text=True)
    if r.returncode:
        sys.stderr.write(r.stdout[-3000:] + r.stderr[-3000:])
        raise SystemExit("firmware build failed")
    data = open(os.path.join(fwdir, "firmware.bin"), "rb").read()
    data += b"\0" * (-len(data) % 4)
    init = os.path.join(out_dir, "gateware", "sim_rom.init")
    depth = sum(1 for _ in open(init))
    words = len(data) // 4
    if words > depth:
        raise SystemExit(f"image ({words} words) exceeds the built ROM ({depth}): "
                         "run python -m soc build --target sim --ethernet")
    with open(init, "w") as f:
        for (w,) in struct.iter_unpack("<I", data):
            f.write(f"{w:08x}\n")
        for _ in range(depth - words):
            f.write("00000000\n")
    print(f"firmware {len(data)} bytes -> {init} ({words}/{depth} words)")


if __name__ == "__main__":
    update(os.path.abspath(sys.argv[1]))
