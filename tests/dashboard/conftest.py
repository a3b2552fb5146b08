"""Fixtures: Debian's chromium (headless) through Selenium + chromium-driver, and dashboards
served in-process on a free loopback port."""
import base64
import shutil
import time
from pathlib import Path

import pytest

CHROMIUM = ("chromium", "chromium-browser")


def _need(what, found):
    if not found:
        pytest.fail(f"{what} not installed: run scripts/setup.sh (it installs chromium and "
                    f"chromium-driver from Debian)", pytrace=False)
    return found


# WebGL (the 3D view) in headless Chromium without a GPU: ANGLE on SwiftShader's Vulkan
# (/usr/lib/chromium/libvk_swiftshader.so, part of Debian's chromium package). --disable-gpu
# keeps the page's compositing in software: without it SwiftShader composites the whole
# window too (~0.55 of a core here, and the page fell seconds behind on a loaded machine);
# WebGL still gets SwiftShader.
WEBGL_FLAGS = ("--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader")


def start_chromium(extra=WEBGL_FLAGS):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    binary = _need("chromium", next((shutil.which(c) for c in CHROMIUM if shutil.which(c)), None))
    driver_bin = _need("chromedriver", shutil.which("chromedriver"))
    opts = webdriver.ChromeOptions()
    opts.binary_location = binary
    for a in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
              "--window-size=1400,1800", "--disable-background-networking") + tuple(extra):
        opts.add_argument(a)
    drv = webdriver.Chrome(service=Service(driver_bin), options=opts)
    drv.set_page_load_timeout(30)
    return drv


@pytest.fixture(scope="session")
def browser():
    drv = start_chromium()
    yield drv
    drv.quit()


@pytest.fixture
def serve(tmp_path):
    """serve(source, motors=None) -> a started Dashboard on a free port; stopped afterwards."""
    from software.dashboard import Dashboard
    started = []

    def start(source, motors=None, **kw):
        kw.setdefault("record_dir", tmp_path / "recordings")
        dash = Dashboard(source.bus, source, motors, port=0, **kw).start()
        source.start()
        started.append((dash, source))
        return dash
    yield start
    for dash, source in started:
        dash.stop()
        source.stop()


def wait_js(drv, expr, timeout=30.0, what=None):
    """Poll a JavaScript expression in the page until truthy (the test polls, the page not)."""
    end = time.time() + timeout
    while time.time() < end:
        v = drv.execute_script(f"return ({expr});")
        if v:
            return v
        time.sleep(0.2)
    raise AssertionError(f"{what or expr}: not true within {timeout} s")


def view3d_pixels(drv, png=None):
    """The 3D view's pixels, read back from its WebGL canvas (kept by preserveDrawingBuffer):
    {"error": the panel's text} when there is no WebGL view, else the share of background
    pixels, the count of pixels off the background and of pixels in each colour the page
    draws stations and sensors in. ``png``: also write the canvas (toDataURL) there."""
    r = drv.execute_script("""
        const v = window.View3D, c = document.getElementById('scene3d');
        if (!v || !c || v.error)
            return {error: (v && v.error) || document.getElementById('view3d').textContent || 'no 3D view'};
        const o = document.createElement('canvas');
        o.width = c.width; o.height = c.height;
        const x = o.getContext('2d');
        x.drawImage(c, 0, 0);
        const d = x.getImageData(0, 0, c.width, c.height).data;
        const rgb = h => [1, 3, 5].map(i => parseInt(h.slice(i, i + 2), 16));
        const off = (i, c) => Math.abs(d[i] - c[0]) + Math.abs(d[i+1] - c[1]) + Math.abs(d[i+2] - c[2]);
        const bg = rgb(v.colours.background);
        const want = {station_A: rgb(v.colours.stations[0]), station_B: rgb(v.colours.stations[1]),
                      sensor: rgb(v.colours.sensor)};
        const counts = Object.fromEntries(Object.keys(want).map(k => [k, 0]));
        let ink = 0, n = d.length / 4;
        for (let i = 0; i < d.length; i += 4) {
            if (off(i, bg) > 30) ink++;
            for (const k in want) if (off(i, want[k]) <= 12) counts[k]++;
        }
        return {ink, background: (n - ink) / n, counts, png: c.toDataURL('image/png')};""")
    if png is not None and "png" in r:
        Path(png).write_bytes(base64.b64decode(r["png"].split(",", 1)[1]))
    r.pop("png", None)
    return r
