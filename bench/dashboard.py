"""Dashboard benchmark: prints ``BENCH <name> <value> <unit>`` lines.

The host simulator (SimSource: two stations, the 14-sensor box wandering, real time) feeds
the tracker; the dashboard pushes every pose over its websocket to a page in headless
Chromium (Debian's chromium + chromium-driver through Selenium). Measured in the page:

- ``dashboard.update_hz``: poses per second reaching the page (last 2 s window);
- ``dashboard.latency_ms``: pose computed (server wall clock when the tracker published it)
  -> handled in the page (same machine, same clock), mean of the last 100 poses;
- ``dashboard.server_hz``: poses per second the tracker published (for comparison).

Usage: .venv/bin/python bench/dashboard.py [--seconds 10] [--smoke]
"""
from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=10.0, help="measuring time after warm-up (default 10)")
    p.add_argument("--smoke", action="store_true", help="quick run (3 s)")
    a = p.parse_args()
    secs = 3.0 if a.smoke else a.seconds
    for tool in ("chromium", "chromedriver"):
        if not shutil.which(tool):
            print(f"error: {tool} not installed: run scripts/setup.sh", file=sys.stderr)
            return 1
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    from software.dashboard import Dashboard, SimSource
    src = SimSource()
    dash = Dashboard(src.bus, src, port=0).start()
    src.start()
    opts = webdriver.ChromeOptions()
    opts.binary_location = shutil.which("chromium")
    for o in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--disable-gpu",
              "--use-angle=swiftshader", "--enable-unsafe-swiftshader"):   # the 3D view's WebGL
        opts.add_argument(o)
    drv = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)
    try:
        drv.get(dash.url)
        end = time.time() + 20
        while time.time() < end and not drv.execute_script("return window.dash && window.dash.poses > 30"):
            time.sleep(0.2)
        time.sleep(secs)
        hz = drv.execute_script("return window.dash.pageRate()")
        lat = drv.execute_script("return window.dash.latencyMs()")
        server = dash.status()["pose_rate_hz"]
    finally:
        drv.quit()
        dash.stop()
        src.stop()
    print(f"BENCH dashboard.update_hz {hz:.1f} Hz")
    print(f"BENCH dashboard.latency_ms {lat if lat is not None else float('nan'):.2f} ms")
    print(f"BENCH dashboard.server_hz {server:.1f} Hz")
    return 0


if __name__ == "__main__":
    sys.exit(main())
