"""Object config upload that adds an object: the simulator lights and tracks it next to its
own; a new object no estimator can track is an error in the page, and the server lives on."""
import numpy as np
from selenium.webdriver.common.by import By

from software.darkroom import scenarios
from software.darkroom.objects import TrackedObject, save_objects
from software.dashboard.sources import SimSource

from .conftest import wait_js


def _upload(browser, path):
    browser.find_element(By.ID, "config").send_keys(str(path))


def test_upload_adds_an_object(browser, serve, tmp_path):
    dash = serve(SimSource())
    browser.get(dash.url)
    wait_js(browser, "window.dash.lastPose.box", 20, "a pose of the simulator's box")
    save_objects([scenarios.box_object("wand", size=(0.25, 0.12, 0.1))], tmp_path / "wand.yaml")
    _upload(browser, tmp_path / "wand.yaml")
    info = wait_js(browser, "document.getElementById('info').textContent.includes('wand') && "
                            "document.getElementById('info').textContent", 10, "info line")
    assert "added wand" in info
    wait_js(browser, "window.dash.lastPose.wand", 20, "a pose of the added object")
    wait_js(browser, "document.querySelector('#objtable tr.obj[data-id=wand]')", 10, "objects table row")
    wait_js(browser, "window.dash.scene.objects.length === 2", 10, "both objects in the 3D view")
    err = wait_js(browser, "window.dash.lastPose.wand.error_mm", 10, "error of the added object")
    assert err < 5.0                      # its truth: the trajectory, 0.35 m along y
    browser.save_screenshot(str(tmp_path / "added_object.png"))

    # two sensors: no estimator can give a pose; refused, nothing changes
    pts = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    nrm = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    save_objects([TrackedObject("pair", pts, nrm)], tmp_path / "pair.json")
    _upload(browser, tmp_path / "pair.json")
    text = wait_js(browser, "document.querySelector('#errors .error') && "
                            "document.querySelector('#errors .error').textContent", 10, "error bar")
    assert "pair.json" in text
    assert len(dash.source.objects) == 2
    n = browser.execute_script("return window.dash.poses")
    wait_js(browser, f"window.dash.poses > {n + 5}", 10, "poses after the refused config")
    browser.save_screenshot(str(tmp_path / "refused_object.png"))
