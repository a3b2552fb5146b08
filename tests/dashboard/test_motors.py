"""The motor panel on the project's Verilator SoC (the shared build/test-sim model of
tests/soc/conftest.py): the `motors` table in the page, and the step-response button plots
the firmware's `step` capture."""
from selenium.webdriver.common.by import By

from software.dashboard.motors import MotorConsole
from software.dashboard.sources import SimSource
from tests.soc.conftest import free_port

from .conftest import wait_js


def test_step_response_in_the_page(browser, serve, sim_build, tmp_path):
    from soc.console import SimConsole
    with SimConsole(sim_build, port=free_port()) as con:
        motors = MotorConsole(con, poll_s=1.0)
        dash = serve(SimSource(), motors)
        browser.get(dash.url)
        wait_js(browser, "document.querySelectorAll('#motortable tr.motor').length === 2", 120,
                "motors table (the sim SoC has 2 virtual boards)")
        browser.find_element(By.ID, "stepms").clear()
        browser.find_element(By.ID, "stepms").send_keys("60")
        browser.find_element(By.ID, "step").click()
        try:
            n = wait_js(browser, "window.dash.step && window.dash.step.samples.length", 300,
                        "step plot")
        except AssertionError as e:     # say what the motor source saw (CI failed here once)
            raise AssertionError(f"{e}; motor source: busy={motors.busy!r} error={motors.error!r}"
                                 f"; server errors: {list(dash.errors)[-3:]!r}; page: "
                                 f"{browser.find_element(By.TAG_NAME, 'body').text[-800:]!r}")
        assert n == 7                                   # 0, 10, ..., 60 ms
        pos = browser.execute_script("return window.dash.step.samples.map(s => s[1])")
        assert pos[0] < 100 and pos[-1] > 3000 and pos == sorted(pos)   # rises towards 9000
        assert browser.find_elements(By.CSS_SELECTOR, "#stepplot canvas")
        # the table follows: motor 0 in position mode, enabled, setpoint 9000
        wait_js(browser, "(() => { const r = window.dash.status.motors.rows[0];"
                         " return r.mode === 'position' && r.en === '1' && r.setpoint === '9000'; })()",
                60, "motor 0 row after the step")
        browser.save_screenshot(str(tmp_path / "motors.png"))
