"""Simulated observations for estimator tests."""
import numpy as np
from scipy.spatial.transform import Rotation

from software.darkroom.estimators import Obs
from software.darkroom.sim import Simulator, static


def observe(stations, obj, R, t, noise=0.0, seed=0, model="libsurvive", cycles=1):
    sim = Simulator(stations, [obj], {obj.id: static(R, t)}, model=model, noise_rad=noise, seed=seed)
    hits = sim.run(0.0, cycles * 4 / 120)
    return Obs([h.station for h in hits], [h.axis for h in hits], [h.sensor for h in hits],
               [h.angle for h in hits])


def errors(pose, R, t):
    """(position error m, rotation error deg)."""
    return (float(np.linalg.norm(pose.t - t)),
            float(np.degrees((Rotation.from_matrix(pose.R).inv() * Rotation.from_matrix(R)).magnitude())))
