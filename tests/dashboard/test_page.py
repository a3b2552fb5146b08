"""The dashboard in a real headless Chromium, on a recorded and a simulated source: every panel
shows real values, the 3D canvas is drawn, a bad object config is an error in the page."""
import json
import time

from selenium.webdriver.common.by import By

from software.dashboard.sources import OOTX_IDS, RecordingSource, SimSource

from .conftest import view3d_pixels, wait_js


def _open(browser, dash):
    browser.get(dash.url)
    wait_js(browser, "document.getElementById('conn').textContent === 'live'", 15, "websocket")


def _upload(browser, path):
    browser.find_element(By.ID, "config").send_keys(str(path))


def _common_panels(browser, tmp_path, name):
    # statistics: non-zero update rates of several sensors
    rates = wait_js(browser, "[...document.querySelectorAll('#ratetable td.hz')]"
                             ".map(e => +e.textContent).filter(v => v > 0).length", 20, "rates")
    assert rates >= 4
    # tracked objects: a pose in the table
    wait_js(browser, "document.querySelector('#objtable td.pos') && "
                     "/\\d/.test(document.querySelector('#objtable td.pos').textContent)", 20, "pose")
    # angles: one plot per station/axis with data
    wait_js(browser, "document.querySelectorAll('#angleplots .uplot').length >= 2", 20, "angle plots")
    # 3D view (WebGL): stations and sensors drawn (pixels read back from the canvas)
    wait_js(browser, "window.dash.scene.objects.length > 0 && window.dash.scene.stations.length > 0", 20, "scene")
    time.sleep(0.5)                       # a status or two drawn with the object in it
    px = view3d_pixels(browser, tmp_path / f"{name}_view3d.png")
    assert not px.get("error"), f"no 3D view: {px['error']}"
    assert px["ink"] > 500 and px["background"] > 0.5, px
    assert min(px["counts"].values()) > 0, px      # both stations and the sensors
    # latency and rate of poses reaching the page
    assert wait_js(browser, "window.dash.poses > 5", 20, "poses in the page")
    browser.save_screenshot(str(tmp_path / f"{name}.png"))


def test_recorded_source(browser, serve, tmp_path):
    src = RecordingSource(__import__("software.darkroom.data", fromlist=["x"]).DEFAULT_REC)
    dash = serve(src)
    _open(browser, dash)
    ids = [f"0x{s.ootx_id:08X}" for s in src.stations]
    shown = wait_js(browser, "[...document.querySelectorAll('#ootx td.ootxid')].map(e => e.textContent)"
                             ".filter(t => t !== '-')", 10, "OOTX ids")
    assert sorted(shown) == sorted(ids)
    _common_panels(browser, tmp_path, "recorded")
    # the truth is libsurvive's POSE: the error column is filled
    wait_js(browser, "/\\d/.test(document.querySelector('#objtable td.err').textContent)", 20, "error")

    bad = tmp_path / "bad_object.json"
    bad.write_text(json.dumps({"id": "T20", "sensors": "not a list"}))
    _upload(browser, bad)
    text = wait_js(browser, "document.querySelector('#errors .error') && "
                            "document.querySelector('#errors .error').textContent", 10, "error bar")
    assert "bad_object.json" in text
    broken = tmp_path / "broken.yaml"
    broken.write_text("objects: [ {id: x\n")
    _upload(browser, broken)
    wait_js(browser, "document.querySelector('#errors .error').textContent.includes('broken.yaml')",
            10, "second error")
    browser.save_screenshot(str(tmp_path / "recorded_bad_config.png"))
    # the server lives on: still pushing poses after the bad uploads
    n = browser.execute_script("return window.dash.poses")
    wait_js(browser, f"window.dash.poses > {n}", 10, "poses after the bad config")


def test_simulated_source(browser, serve, tmp_path):
    dash = serve(SimSource())
    _open(browser, dash)
    _common_panels(browser, tmp_path, "simulated")
    # both OOTX frames decoded from the bit streams (~3 s each), B's corrupted first frame bad
    shown = wait_js(browser, "(() => { const t = [...document.querySelectorAll('#ootx td.ootxid')]"
                             ".map(e => e.textContent); return t.every(x => x !== '-') && t; })()",
                    20, "both OOTX ids")
    assert shown == [f"0x{i:08X}" for i in OOTX_IDS]
    assert browser.find_elements(By.CSS_SELECTOR, "#ootx tr.station td.badframes")[1].text == "1"
    # the simulator's truth: sub-millimetre errors
    err = float(wait_js(browser, "(() => { const t = document.querySelector('#objtable td.err').textContent;"
                                 " return /\\d/.test(t) && t; })()", 10, "error mm"))
    assert err < 5.0
    # estimator choice reaches the tracker
    browser.execute_script("const s = document.getElementById('estimator'); s.value = 'tpe';"
                           "s.dispatchEvent(new Event('change'));")
    wait_js(browser, "window.dash.status.estimator === 'tpe'", 10, "estimator")
    wait_js(browser, "(window.dash.lastPose.box || {}).method && window.dash.lastPose.box.method.startsWith('tpe')",
            10, "tpe poses")
    # recording on, then off: a JSONL file of the bus traffic
    browser.find_element(By.ID, "record").click()
    wait_js(browser, "window.dash.status.recording", 10, "recording on")
    path = browser.execute_script("return window.dash.status.recording")
    n = browser.execute_script("return window.dash.poses")
    wait_js(browser, f"window.dash.poses > {n + 3}", 10, "poses while recording")
    browser.find_element(By.ID, "record").click()
    wait_js(browser, "!window.dash.status.recording", 10, "recording off")
    lines = open(path).read().splitlines()
    assert lines and {json.loads(l)["topic"] for l in lines} >= {"pose", "angles"}
    # calibration panel: the board fit recovers both stations' OOTX calibration
    browser.find_element(By.ID, "calibfit").click()
    errs = wait_js(browser, "window.dash.calib && window.dash.calib.stations.map(s => s.angle_error_urad)",
                   60, "calibration fit")
    assert len(errs) == 2 and max(errs) < 50      # urad; uncalibrated is ~60000
    assert len(browser.find_elements(By.CSS_SELECTOR, "#calibresult .calibstation")) == 2
    browser.save_screenshot(str(tmp_path / "simulated_tpe.png"))
