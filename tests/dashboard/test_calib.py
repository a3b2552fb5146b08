"""The calibration panel in headless Chromium on the recorded source: each of the tracker's fits
chosen in the page and run on the replayed angles; the page's numbers are what the darkroom
function returns on the same samples (the result names its time window), the station poses
also against the recording's libsurvive station poses. Too little data is an error in the
page, and the server keeps serving."""
import numpy as np
import pytest
from selenium.webdriver.common.by import By

from software.dashboard.sources import RecordingSource
from software.darkroom.agreement import static_pose
from software.darkroom.bundle import samples_to_obs
from software.darkroom.calibfit import fit_from_motion
from software.darkroom.calibration import DEFAULT_MODEL, get_model
from software.darkroom.data import DEFAULT_REC
from software.darkroom.lighthouse import Station
from software.darkroom.selfcal import self_calibrate
from software.darkroom.stationpose import compare_stations, from_static_object, merge_objects, refine_from_motion

from .conftest import wait_js
from .test_page import _open

M = get_model(DEFAULT_MODEL)
# the bundle fits cost seconds per 0.1 s of angles on this machine: short windows, T20 (24
# sensors, ~40 % of the recording's angles)
SHORT_S, OBJ = 0.3, "T20"
# station poses from both static devices vs libsurvive's, measured on the whole recording
# (tests/darkroom/test_stationpose.py): A 62 mm / 1.33 deg, B 9 mm / 0.30 deg; a 1 s window
# measured the same within 2 mm / 0.03 deg. Allowed: 1.5x that.
POSE_TOL = {"A": (95.0, 2.0), "B": (15.0, 0.45)}


def _run(browser, fit, window_s, obj=""):
    n = browser.execute_script("return window.dash.calibN || 0")
    poses = browser.execute_script("return window.dash.poses")
    browser.execute_script(
        "document.getElementById('calibname').value = arguments[0];"
        "document.getElementById('calibwindow').value = arguments[1];"
        "document.getElementById('calibobject').value = arguments[2];", fit, str(window_s), obj)
    browser.find_element(By.ID, "calibfit").click()
    m = wait_js(browser, f"window.dash.calibN > {n} && window.dash.calib.fit === '{fit}' && window.dash.calib",
                120, f"{fit} result")
    # the fit ran in a worker thread: poses kept reaching the page meanwhile
    assert browser.execute_script("return window.dash.poses") > poses
    return m


def _same_samples(src, m):
    t0, t1 = m["window"]
    win = [s for s in src.samples if t0 <= s[0] <= t1]
    assert len(win) == m["n_samples"]
    return win


def _rows(win, oid):
    return samples_to_obs([(t, s, k, a, ang) for t, o, s, k, a, ang in win if o == oid])


def _page_numbers(browser, css):
    return [float(e.text) for e in browser.find_elements(By.CSS_SELECTOR, f"#calibresult {css}")]


def test_recorded_source_fits(browser, serve, tmp_path):
    src = RecordingSource(DEFAULT_REC)
    dash = serve(src)
    _open(browser, dash)
    wait_js(browser, "window.dash.poses > 3 && document.getElementById('calibname').options.length >= 5",
            20, "poses and the fit choice")
    assert browser.execute_script("return [...document.getElementById('calibname').options].map(o => o.value)") \
        == ["board", "station-poses", "station-refine", "calib-motion", "selfcal"]

    # too little data: an error in the page, the server serves on
    browser.execute_script("document.getElementById('calibname').value = 'selfcal';"
                           "document.getElementById('calibwindow').value = '0.005';")
    browser.find_element(By.ID, "calibfit").click()
    text = wait_js(browser, "[...document.querySelectorAll('#errors .error')].map(e => e.textContent)"
                            ".find(t => t.includes('self-calibration'))", 20, "too-little-data error")
    assert "only" in text and "needs 100" in text
    n = browser.execute_script("return window.dash.poses")
    wait_js(browser, f"window.dash.poses > {n}", 10, "poses after the error")

    # station poses from both static devices at libsurvive's POSE
    m = _run(browser, "station-poses", 1.0)
    win = _same_samples(src, m)
    parts = []
    for d in m["objects_used"]:
        obs, _ = _rows(win, d)
        parts.append((src.sess.objects[d].points, obs, static_pose(src.sess.reference(d))))
    assert sorted(m["objects_used"]) == ["HMD", "T20"]
    est, rms = from_static_object(*merge_objects(parts), src.stations, M)
    ref = compare_stations(est, src.sess.stations)
    assert [s["station"] for s in m["stations"]] == ["A", "B"]
    for s, e in zip(m["stations"], est):
        assert s["position"] == pytest.approx(e.t.tolist(), abs=1e-9)
        assert s["rms_urad"] == pytest.approx(rms[e.index] * 1e6, rel=1e-9)
        assert s["pos_err_mm"] == pytest.approx(ref[e.index]["pos_mm"], rel=1e-9)
        lim_mm, lim_deg = POSE_TOL[s["station"]]
        assert s["pos_err_mm"] < lim_mm and s["rot_err_deg"] < lim_deg, s
    assert _page_numbers(browser, ".poserr") == pytest.approx([s["pos_err_mm"] for s in m["stations"]], abs=0.051)
    browser.save_screenshot(str(tmp_path / "calib_station_poses.png"))

    # station B refined from T20's angles, A the gauge
    m = _run(browser, "station-refine", SHORT_S, OBJ)
    obs, times = _rows(_same_samples(src, m), OBJ)
    est, res = refine_from_motion(src.sess.objects[OBJ].points, obs, times, src.stations, M, fixed=0)
    assert m["rms_urad"] == pytest.approx(res.rms * 1e6, rel=1e-6)
    assert m["stations"][1]["position"] == pytest.approx(est[1].t.tolist(), abs=1e-7)
    assert m["stations"][0]["pos_err_mm"] == 0.0 and m["stations"][0]["fixed"]
    assert _page_numbers(browser, ".rms") == pytest.approx([res.rms * 1e6] * 2, abs=0.051)

    # both stations' ten parameters from T20, started uncalibrated; OOTX is the truth
    m = _run(browser, "calib-motion", SHORT_S, OBJ)
    obs, times = _rows(_same_samples(src, m), OBJ)
    blank = [Station(s.index, s.R, s.t, None, s.name, s.ootx_id) for s in src.stations]
    fits, res = fit_from_motion(src.sess.objects[OBJ].points, obs, times, blank, M, iterations=1)
    for s in m["stations"]:
        k = "AB".index(s["station"])
        assert s["vec"] == pytest.approx(fits[k].vec.tolist(), abs=1e-9)
        assert s["angle_error_urad"] is not None and s["uncalibrated_urad"] > 0
    assert len(browser.find_elements(By.CSS_SELECTOR, "#calibresult .calibstation pre")) == 2
    assert len(_page_numbers(browser, ".angerr")) == 2

    # T20's sensor positions
    m = _run(browser, "selfcal", 1.0, OBJ)   # 30 sweeps/s: a sensor needs ~1 s for 20 angles
    obs, times = _rows(_same_samples(src, m), OBJ)
    r = self_calibrate(src.sess.objects[OBJ], obs, times, src.stations, M)
    o = m["objects"][0]
    assert o["id"] == OBJ and o["calibrated"] == int((r.n_angles >= 20).sum()) >= 3
    assert o["moved_mm"] == pytest.approx((r.moved * 1e3).tolist(), abs=1e-6)
    assert _page_numbers(browser, ".ncal") == [o["calibrated"]]
    browser.save_screenshot(str(tmp_path / "calib_selfcal.png"))
    assert np.isfinite(o["rms_urad"])


def test_simulated_source_fits(browser, serve):
    """The simulator's object wanders: the station-pose fit (objects at rest) refuses it with an
    error in the page; self-calibration's result is scored against the config (the truth here):
    65 urad noise at ~2.5 m is ~0.16 mm per angle, 1 s gave a median of 1.0 mm over the sensors
    seen 20 times (point prior 5 mm): allowed 3 mm."""
    from software.dashboard.sources import SimSource
    dash = serve(SimSource())
    _open(browser, dash)
    wait_js(browser, "window.dash.poses > 10 && document.getElementById('calibname').options.length >= 5",
            20, "poses and the fit choice")
    browser.execute_script("document.getElementById('calibname').value = 'station-poses';"
                           "document.getElementById('calibwindow').value = '1';")
    browser.find_element(By.ID, "calibfit").click()
    text = wait_js(browser, "[...document.querySelectorAll('#errors .error')].map(e => e.textContent)"
                            ".find(t => t.includes('station poses'))", 20, "moving-object error")
    assert "moving: box" in text
    m = _run(browser, "selfcal", 1.0)
    o = m["objects"][0]
    assert m["reference"] == "simulator truth" and o["truth"]
    assert o["calibrated"] >= 3 and o["moved_median_mm"] < 3.0, o
    assert _page_numbers(browser, ".moved") == pytest.approx([o["moved_median_mm"]], abs=0.0051)
