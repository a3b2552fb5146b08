"""DarkRoom: host-side lighthouse (HTC Vive v1) tracking for the Roboy FPGA SoC.

Pipeline: FPGA result words / recordings -> angle samples -> calibrated lighthouse
model -> pose estimators (triangulation, TPE, MLPE, EPnP + least-squares refinement)
-> outputs (CSV, JSON lines, UDP, plots) and a publish/subscribe bus.

Conventions used everywhere in this package (see docs/darkroom.md):
- angles in radians, centred at 0 (sweep angle - pi/2); axis 0 = horizontal sweep
  (azimuth, libsurvive "x"), axis 1 = vertical sweep (elevation, libsurvive "y");
- station frame as libsurvive: +X right, +Y up, -Z forward (out of the station);
- poses are object-to-world (p_world = R @ p_obj + t), lengths in metres,
  quaternions (w, x, y, z).
"""
