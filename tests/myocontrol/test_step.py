"""Thesis Fig 4.1 in Verilator: 0 -> 9000 ticks at 100 Hz, P vs PD on THESIS_PLANT."""
import shutil

import pytest

from cores.myocontrol import step_plot


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("verilator") is None, reason="verilator not installed")
def test_step_response_p_vs_pd(tmp_path):
    binary = step_plot.build(str(tmp_path))
    (_, kp, kd0), (_, _, kd) = step_plot.GAINS
    p = step_plot.metrics(step_plot.run(binary, kp, kd0, seconds=0.3))
    pd = step_plot.metrics(step_plot.run(binary, kp, kd, seconds=0.3))
    # P only: reaches 9000 in ~85-95 ms (incl. 20 ms until the first PWM at 100 Hz),
    # overshoots, swings back below the target (secondary oscillation), settles ~150 ms
    assert 0.07 < p["rise_s"] < 0.11
    assert p["overshoot"] > 0.05 and p["undershoot"] > 0.005
    assert 0.12 < p["settle_s"] < 0.18
    # D removes the secondary oscillation and settles sooner
    assert pd["undershoot"] < 0.002 and pd["overshoot"] < p["overshoot"] / 3
    assert pd["settle_s"] < p["settle_s"] - 0.03
