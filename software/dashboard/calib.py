"""The calibration panel: the tracker's calibration fit (software/darkroom/calibfit.py, the
thesis' planar board at known poses, as `python -m software.darkroom calib-fit`) run on the
source's stations, their OOTX calibration being the truth the fit is scored against."""
from __future__ import annotations

import numpy as np

from software.darkroom.errors import DarkRoomError

__all__ = ["board_fit"]


def board_fit(stations, model="libsurvive", cycles=4, noise_rad=65e-6, seed=0):
    """Per station with a calibration: fitted table, RMS residual, angle error (urad)."""
    from software.darkroom.calibfit import angle_error, board_object, board_poses, fit_known_points
    from software.darkroom.calibration import get_model
    from software.darkroom.sim import Simulator, static
    model = get_model(model)
    board = board_object()
    out = []
    for st in stations or []:
        if st.cal is None:
            continue
        P, ax, an = [], [], []
        for i, (R, t) in enumerate(board_poses(st)):
            hits = Simulator([st], [board], {board.id: static(R, t)}, noise_rad=noise_rad,
                             seed=seed + i).run(0.0, cycles * 4 / 120)
            P.append(st.to_station(board.points[[h.sensor for h in hits]] @ R.T + t))
            ax += [h.axis for h in hits]
            an += [h.angle for h in hits]
        f = fit_known_points(np.vstack(P), np.array(ax), np.array(an), model, station=st.index)
        out.append({"station": "AB"[st.index], "table": f.table(st.cal), "rms_urad": f.rms * 1e6,
                    "angle_error_urad": angle_error(f.cal, st.cal, model) * 1e6,
                    "uncalibrated_urad": angle_error(None, st.cal, model) * 1e6})
    if not out:
        raise DarkRoomError("calibration fit: no station with a calibration yet (OOTX not decoded "
                            "or stations not located)")
    return out
