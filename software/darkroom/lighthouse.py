"""Lighthouse geometry: station frame, tilt-aware sweep planes (thesis eq. 3.1-3.4), stations.

Station frame (libsurvive's, used for all station-local maths here): +X right, +Y up,
-Z forward. The thesis draws the same station with x right, y forward, z up; the fixed
rotation THESIS_FROM_STATION maps between the two so eq. 3.1-3.3 can be used verbatim.
Sweep angles of the thesis are phi = x + pi/2 (axis 0) and theta = y + pi/2 (axis 1),
where x, y are this package's centred angles.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

#: thesis (x right, y forward, z up) from station (X right, Y up, Z backward)
THESIS_FROM_STATION = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def plane_angles(P, tilt0=0.0, tilt1=0.0):
    """Ideal centred sweep angles (x, y) in rad of station-frame points P (N,3), with the
    sweep planes tilted by tilt0/tilt1 rad as in thesis eq. 3.1/3.2 (no axis offset).

    Inverse of :func:`ray_from_angles`: P lies in both sweep planes of the returned angles.
    """
    Pt = np.atleast_2d(P) @ THESIS_FROM_STATION.T
    xt, yt, zt = Pt[:, 0], Pt[:, 1], Pt[:, 2]
    phi = np.arctan2(yt, xt - zt * np.tan(tilt0))
    theta = np.arctan2(yt, xt * np.tan(tilt1) - zt)
    return np.stack([phi - np.pi / 2, theta - np.pi / 2], axis=-1)


def ray_from_angles(x, y, tilt0=0.0, tilt1=0.0):
    """Unit ray(s) (N,3, station frame) towards a sensor from ideal (calibrated) centred
    angles x (axis 0) and y (axis 1) in rad, by intersecting the two tilt-aware sweep
    planes (thesis eq. 3.1-3.3 with d_axis = 0)."""
    phi = np.asarray(x, dtype=float) + np.pi / 2
    theta = np.asarray(y, dtype=float) + np.pi / 2
    zero = np.zeros_like(phi)
    # eq. 3.1: horizontal-motor plane normal; eq. 3.2: vertical-motor plane normal
    n_h = np.cross(np.stack([zero, np.sin(theta), -np.cos(theta)], -1),
                   np.stack([np.cos(tilt1) + zero, zero, np.sin(tilt1) + zero], -1))
    n_v = np.cross(np.stack([np.cos(phi), np.sin(phi), zero], -1),
                   np.stack([np.sin(tilt0) + zero, zero, np.cos(tilt0) + zero], -1))
    p = np.cross(n_v, n_h)  # eq. 3.3 (normalised below instead of dividing by |.|^2)
    p /= np.linalg.norm(p, axis=-1, keepdims=True)
    p *= np.sign(p[..., 1:2])  # the ray points out of the station (thesis y forward)
    return np.atleast_2d(p @ THESIS_FROM_STATION)  # back to the station frame


def pseudo_pixels(P):
    """Station-frame points (N,3) -> pseudo-pixels (u, v) = (X/-Z, Y/-Z) (thesis eq. 3.7/3.8)."""
    P = np.atleast_2d(P)
    return np.stack([P[:, 0] / -P[:, 2], P[:, 1] / -P[:, 2]], axis=-1)


@dataclass
class Station:
    """A base station: index 0 = A (lh0, mode A), 1 = B (lh1); pose station-to-world
    (p_world = R @ p_station + t, metres); ``cal`` is a StationCal or None (uncalibrated)."""

    index: int
    R: np.ndarray
    t: np.ndarray
    cal: object = None
    name: str = ""
    ootx_id: int | None = None
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.index not in (0, 1):
            raise ValueError(f"station index must be 0 (A) or 1 (B), got {self.index!r}")
        self.R = np.asarray(self.R, dtype=float).reshape(3, 3)
        self.t = np.asarray(self.t, dtype=float).reshape(3)
        self.name = self.name or "AB"[self.index]

    @classmethod
    def from_pose7(cls, index, pose7, cal=None, **kw):
        """From (x, y, z, qw, qx, qy, qz) as libsurvive writes LH_POSE / the .json 'pose'."""
        p = np.asarray(pose7, dtype=float)
        R = Rotation.from_quat(p[3:7], scalar_first=True).as_matrix()
        return cls(index=index, R=R, t=p[:3], cal=cal, **kw)

    def to_station(self, Pw):
        """World points (N,3) -> station frame."""
        return (np.atleast_2d(Pw) - self.t) @ self.R

    def to_world(self, Ps):
        """Station-frame points or directions (N,3) -> world (directions: use R only)."""
        return np.atleast_2d(Ps) @ self.R.T + self.t


def triangulate(origins, dirs):
    """Least-squares point closest to K rays (origins (K,3), unit dirs (K,3)), metres.

    Returns (point, rms distance of the point to the rays)."""
    I = np.eye(3)
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for o, d in zip(origins, dirs):
        M = I - np.outer(d, d)  # projector orthogonal to the ray
        A += M
        b += M @ o
    p = np.linalg.solve(A, b)
    dist = [np.linalg.norm((I - np.outer(d, d)) @ (p - o)) for o, d in zip(origins, dirs)]
    return p, float(np.sqrt(np.mean(np.square(dist))))
