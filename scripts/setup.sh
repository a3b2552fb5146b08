#!/usr/bin/env bash
# Idempotent setup for a fresh Debian 12 machine: apt packages + a pinned venv in .venv.
# Re-running is cheap: each step checks for what it installs first.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
VENV=${VENV:-$ROOT/.venv}
STAMP=$VENV/.setup-stamp

APT_PKGS=(verilator gcc-riscv64-unknown-elf binutils-riscv64-unknown-elf libevent-dev
          libjson-c-dev zlib1g-dev build-essential iverilog tshark iproute2 python3-venv
          chromium chromium-driver)
# ping: the PC's own IP stack pinging a CN through the MN's virtual Ethernet bridge
# (tests/host/test_mnport.py)
APT_PKGS+=(iputils-ping)
# ccache: the builds of one `make test` share their C/C++ objects (sim/ccache.py)
APT_PKGS+=(ccache)
# The PC side's ROS 1 node (software/host/ros.py; docs/host.md "PC side"): Debian's own ROS 1
# (Noetic-era, for the system python3): roscore + rospy + the message packages and tf2.
# ~125 packages, 22.5 MB download, ~235 MB on disk, ~25 s to install.
APT_PKGS+=(ros-core python3-rospy python3-tf2-ros python3-sensor-msgs python3-geometry-msgs
           python3-std-msgs python3-tf2-msgs)
# npm only when no npm is on PATH: machines with NodeSource's nodejs (which ships npm) cannot
# install Debian's npm beside it (apt: "held broken packages").
command -v npm >/dev/null || APT_PKGS+=(npm)

need_apt=()
for p in "${APT_PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || need_apt+=("$p")
done
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "[setup] apt: installing ${need_apt[*]}"
  if [ "$(id -u)" != 0 ]; then
    SUDO=sudo; command -v sudo >/dev/null || { echo "[setup] ERROR: need root (or sudo) to install: ${need_apt[*]}" >&2; exit 1; }
  else SUDO=; fi
  export DEBIAN_FRONTEND=noninteractive
  # tshark asks whether non-root users may capture: answer no, unattended.
  echo "wireshark-common wireshark-common/install-setuid boolean false" | $SUDO debconf-set-selections
  $SUDO apt-get -o DPkg::Lock::Timeout=600 update -qq
  $SUDO apt-get -o DPkg::Lock::Timeout=600 install -y -qq --no-install-recommends "${need_apt[@]}" \
    || { echo "[setup] ERROR: apt-get could not install: ${need_apt[*]}" >&2; exit 1; }
fi

for tool in verilator riscv64-unknown-elf-gcc iverilog tshark chromium chromedriver npm roscore ping ccache; do
  command -v "$tool" >/dev/null || { echo "[setup] ERROR: '$tool' missing after apt install" >&2; exit 1; }
done

PY=${PYTHON:-python3}
if [ ! -x "$VENV/bin/python" ]; then
  echo "[setup] creating venv $VENV"
  "$PY" -m venv "$VENV" || { echo "[setup] ERROR: '$PY -m venv' failed (python3-venv missing?)" >&2; exit 1; }
fi
REQ=$ROOT/requirements.txt
if [ ! -f "$STAMP" ] || [ "$REQ" -nt "$STAMP" ] || [ "$ROOT/pyproject.toml" -nt "$STAMP" ]; then
  echo "[setup] pip: installing pinned packages from requirements.txt"
  "$VENV/bin/python" -m pip install -q --upgrade pip==24.3.1
  "$VENV/bin/python" -m pip install -q -r "$REQ" \
    || { echo "[setup] ERROR: pip could not install requirements.txt" >&2; exit 1; }
  # the project itself (editable) only into its own venv: a venv shared with another
  # checkout (a symlinked .venv in a git worktree) keeps pointing at that checkout
  if [ "$(readlink -f "$VENV")" = "$(readlink -f "$ROOT")/.venv" ]; then
    "$VENV/bin/python" -m pip install -q --no-deps -e "$ROOT" \
      || { echo "[setup] ERROR: pip could not install the project itself" >&2; exit 1; }
  else
    echo "[setup] $VENV is another checkout's venv: the project is not installed into it"
  fi
  touch "$STAMP"
fi
# The dashboard's plotting library, bundled locally (the page loads nothing from the internet):
# the pinned npm package, unpacked into an ignored folder.
UPLOT=1.6.32
VENDOR=$ROOT/software/dashboard/static/vendor
if [ ! -f "$VENDOR/.uplot-$UPLOT" ]; then
  echo "[setup] npm: fetching uplot@$UPLOT for the dashboard"
  tmp=$(mktemp -d)
  (cd "$tmp" && npm pack "uplot@$UPLOT" --silent >/dev/null && tar xzf "uplot-$UPLOT.tgz") \
    || { rm -rf "$tmp"; echo "[setup] ERROR: npm could not fetch uplot@$UPLOT" >&2; exit 1; }
  mkdir -p "$VENDOR"
  cp "$tmp/package/dist/uPlot.iife.min.js" "$tmp/package/dist/uPlot.min.css" "$tmp/package/LICENSE" "$VENDOR/"
  rm -rf "$tmp"
  touch "$VENDOR/.uplot-$UPLOT"
fi
# three.js for the 3D view (ES modules: the core, its module entry and OrbitControls).
THREE=0.187.0
if [ ! -f "$VENDOR/.three-$THREE" ]; then
  echo "[setup] npm: fetching three@$THREE for the dashboard"
  tmp=$(mktemp -d)
  (cd "$tmp" && npm pack "three@$THREE" --silent >/dev/null && tar xzf "three-$THREE.tgz") \
    || { rm -rf "$tmp"; echo "[setup] ERROR: npm could not fetch three@$THREE" >&2; exit 1; }
  rm -rf "$VENDOR/three"; mkdir -p "$VENDOR/three"
  cp "$tmp/package/build/three.module.js" "$tmp/package/build/three.core.js" \
     "$tmp/package/examples/jsm/controls/OrbitControls.js" "$VENDOR/three/"
  cp "$tmp/package/LICENSE" "$VENDOR/three/LICENSE"
  rm -rf "$tmp"
  touch "$VENDOR/.three-$THREE"
fi

echo "[setup] ok: $("$VENV/bin/python" -c 'import amaranth, litex, migen; print("amaranth", amaranth.__version__)')"
