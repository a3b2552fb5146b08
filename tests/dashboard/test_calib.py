"""The calibration panel in headless Chromium on the recorded source: each of the tracker's fits
chosen in the page and run on the replayed angles; the page's numbers are what the darkroom
function returns on the same samples (the result names its time window), the station poses
also against the recording's libsurvive station poses. Too little data is an error in the
page, and the server keeps serving."""
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor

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


def _run(browser, fit, window_s, obj="", src=None):
    """Choose ``fit`` in the page, run it, return its result (an error in the page fails)."""
    if src is not None:   # a replay's next pass starts with an empty history: wait for the window
        end = time.time() + 15
        while time.time() < end:
            w = src.window(window_s)
            if w and w[-1][0] - w[0][0] >= 0.9 * window_s:
                break
            time.sleep(0.1)
    n = browser.execute_script("return window.dash.calibN || 0")
    errors = browser.execute_script("return document.querySelectorAll('#errors .error').length")
    poses = browser.execute_script("return window.dash.poses")
    browser.execute_script(
        "document.getElementById('calibname').value = arguments[0];"
        "document.getElementById('calibwindow').value = arguments[1];"
        "document.getElementById('calibobject').value = arguments[2];", fit, str(window_s), obj)
    browser.find_element(By.ID, "calibfit").click()
    wait_js(browser, f"(window.dash.calibN > {n} && window.dash.calib.fit === '{fit}') || "
                     f"document.querySelectorAll('#errors .error').length > {errors}", 120, f"{fit} result")
    m = browser.execute_script(f"return window.dash.calibN > {n} && window.dash.calib")
    assert m, browser.find_element(By.CSS_SELECTOR, "#errors .error").text
    # the fit ran in a worker: poses kept reaching the page meanwhile
    assert browser.execute_script("return window.dash.poses") > poses
    return m


def _same_samples(src, m):
    t0, t1 = m["window"]
    win = [s for s in src.samples if t0 <= s[0] <= t1]
    assert len(win) == m["n_samples"]
    return win


def _rows(win, oid):
    return samples_to_obs([(t, s, k, a, ang) for t, o, s, k, a, ang in win if o == oid])


def _shot(browser, path):
    browser.execute_script("document.getElementById('calibration').scrollIntoView()")
    browser.save_screenshot(str(path))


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
    m = _run(browser, "station-poses", 1.0, src=src)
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
    _shot(browser, tmp_path / "calib_station_poses.png")

    # the bundle fits: each result's darkroom reference computed in a process of its own while
    # the page runs the next (in this process's threads it would take turns at the GIL with
    # the replay's tracker, 4x slower)
    pool = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn"))
    obj, refs = src.sess.objects[OBJ], {}
    try:
        # station B refined from T20's angles, A the gauge
        m_ref = _run(browser, "station-refine", SHORT_S, OBJ, src)
        refs["refine"] = pool.submit(_ref_refine, obj, _rows(_same_samples(src, m_ref), OBJ), src.stations)
        assert m_ref["stations"][0]["pos_err_mm"] == 0.0 and m_ref["stations"][0]["fixed"]
        assert _page_numbers(browser, ".rms") == pytest.approx([m_ref["rms_urad"]] * 2, abs=0.051)

        # both stations' ten parameters from T20, started uncalibrated; OOTX is the truth
        m_cal = _run(browser, "calib-motion", SHORT_S, OBJ, src)
        refs["cal"] = pool.submit(_ref_calib_motion, obj, _rows(_same_samples(src, m_cal), OBJ), src.stations)
        for s in m_cal["stations"]:
            assert s["angle_error_urad"] is not None and s["uncalibrated_urad"] > 0
        assert len(browser.find_elements(By.CSS_SELECTOR, "#calibresult .calibstation pre")) == 2
        assert _page_numbers(browser, ".angerr") == pytest.approx(
            [s["angle_error_urad"] for s in m_cal["stations"]], abs=0.051)

        # T20's sensor positions (30 sweeps/s: a sensor needs ~1 s for 20 angles)
        m_sc = _run(browser, "selfcal", 1.0, OBJ, src)
        refs["selfcal"] = pool.submit(_ref_selfcal, obj, _rows(_same_samples(src, m_sc), OBJ), src.stations)
        o = m_sc["objects"][0]
        assert _page_numbers(browser, ".ncal") == [o["calibrated"]] and np.isfinite(o["rms_urad"])
        _shot(browser, tmp_path / "calib_selfcal.png")

        rms, t_b = refs["refine"].result(timeout=300)
        assert m_ref["rms_urad"] == pytest.approx(rms * 1e6, rel=1e-6)
        assert m_ref["stations"][1]["position"] == pytest.approx(t_b, abs=1e-7)
        vecs = refs["cal"].result(timeout=300)
        for s in m_cal["stations"]:
            assert s["vec"] == pytest.approx(vecs["AB".index(s["station"])], abs=1e-9)
        n_cal, moved_mm = refs["selfcal"].result(timeout=300)
        assert o["id"] == OBJ and o["calibrated"] == n_cal >= 3
        assert o["moved_mm"] == pytest.approx(moved_mm, abs=1e-6)
    finally:
        pool.shutdown(cancel_futures=True)


def _ref_refine(obj, rows, stations):
    est, res = refine_from_motion(obj.points, *rows, stations, M, fixed=0)
    return res.rms, est[1].t.tolist()


def _ref_calib_motion(obj, rows, stations):
    blank = [Station(s.index, s.R, s.t, None, s.name, s.ootx_id) for s in stations]
    fits, _ = fit_from_motion(obj.points, *rows, blank, M, iterations=1)
    return {k: f.vec.tolist() for k, f in fits.items()}


def _ref_selfcal(obj, rows, stations):
    r = self_calibrate(obj, *rows, stations, M)
    return int((r.n_angles >= 20).sum()), (r.moved * 1e3).tolist()


def test_simulated_source_fits(browser, serve):
    """The simulator's object wanders: the station-pose fit (objects at rest) refuses it with an
    error in the page; self-calibration's result is scored against the config (the truth here):
    65 urad noise at ~2.5 m is ~0.16 mm per angle, 1 s gave a median of 1.0 mm over the sensors
    seen 20 times (point prior 5 mm): allowed 3 mm."""
    from software.dashboard.sources import SimSource
    src = SimSource()
    dash = serve(src)
    _open(browser, dash)
    wait_js(browser, "window.dash.poses > 10 && document.getElementById('calibname').options.length >= 5",
            20, "poses and the fit choice")
    browser.execute_script("document.getElementById('calibname').value = 'station-poses';"
                           "document.getElementById('calibwindow').value = '1';")
    browser.find_element(By.ID, "calibfit").click()
    text = wait_js(browser, "[...document.querySelectorAll('#errors .error')].map(e => e.textContent)"
                            ".find(t => t.includes('station poses'))", 20, "moving-object error")
    assert "moving: box" in text
    m = _run(browser, "selfcal", 1.0, src=src)
    o = m["objects"][0]
    assert m["reference"] == "simulator truth" and o["truth"]
    assert o["calibrated"] >= 3 and o["moved_median_mm"] < 3.0, o
    assert _page_numbers(browser, ".moved") == pytest.approx([o["moved_median_mm"]], abs=0.0051)
