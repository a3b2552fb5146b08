"""The 3D view without WebGL: the panel says so (an error, not a blank canvas), and the pixel
check the page tests rely on reports it instead of counting pixels."""
from software.dashboard.sources import SimSource

from .conftest import start_chromium, view3d_pixels, wait_js


def test_no_webgl_is_an_error_in_the_panel(serve, tmp_path):
    drv = start_chromium(extra=("--disable-webgl", "--disable-3d-apis"))
    try:
        dash = serve(SimSource())
        drv.get(dash.url)
        text = wait_js(drv, "window.View3D && window.View3D.error", 20, "3D view error")
        assert "WebGL" in text
        assert "WebGL" in drv.find_element("id", "view3d").text
        assert "WebGL" in view3d_pixels(drv)["error"]
        # the rest of the page lives on
        wait_js(drv, "window.dash.poses > 0", 20, "poses without the 3D view")
        drv.save_screenshot(str(tmp_path / "no_webgl.png"))
    finally:
        drv.quit()
