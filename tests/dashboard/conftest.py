"""Fixtures: Debian's chromium (headless) through Selenium + chromium-driver, and dashboards
served in-process on a free loopback port."""
import shutil
import time

import pytest

CHROMIUM = ("chromium", "chromium-browser")


def _need(what, found):
    if not found:
        pytest.fail(f"{what} not installed: run scripts/setup.sh (it installs chromium and "
                    f"chromium-driver from Debian)", pytrace=False)
    return found


@pytest.fixture(scope="session")
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    binary = _need("chromium", next((shutil.which(c) for c in CHROMIUM if shutil.which(c)), None))
    driver_bin = _need("chromedriver", shutil.which("chromedriver"))
    opts = webdriver.ChromeOptions()
    opts.binary_location = binary
    for a in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--disable-gpu",
              "--window-size=1400,1800", "--disable-background-networking"):
        opts.add_argument(a)
    drv = webdriver.Chrome(service=Service(driver_bin), options=opts)
    drv.set_page_load_timeout(30)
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


def canvas_ink(drv, css):
    """Pixels of a canvas that differ from its top-left (background) pixel."""
    return drv.execute_script("""
        const c = document.querySelector(arguments[0]);
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let n = 0;
        for (let i = 0; i < d.length; i += 4)
            if (Math.abs(d[i] - d[0]) + Math.abs(d[i+1] - d[1]) + Math.abs(d[i+2] - d[2]) > 30) n++;
        return n;""", css)
