# The default scene of `make sim` (`python -m soc demo`): copy it, edit it, run it with
# `python -m soc demo --scene my.yaml`. Units: metres, seconds, degrees. World frame: the
# tracked object's pose while it rests at the start (the host locates the stations from it).
# The scene is the simulation's truth; the host tracker never reads it (docs/simulation.md).
duration_s: 4.6          # light generated for this long = the run's simulated time
seed: 1                  # sync-width and sweep-width noise of the virtual stations
stations:                # lighthouse v1: A (mode 0) and B (mode 1); either may be left out
  A:
    position: [-1.5, 0.5, 2.5]
    look_at: [0, 0, 0]
    ootx_start_s: 0.1    # its first OOTX frame starts here (one bit per sync, ~3 s a frame)
    corrupt_frames: 0    # frames with a bad CRC sent first (the gateware must count, not use them)
    ootx:                # the payload fields (protocol 6), as the shared recording's station A
      id: 0x0AA54F65
      fw_version: 0x6D06
      hw_version: 9
      unlock_count: 4
      accel_x: 0
      accel_y: 127
      accel_z: 2
      phase0: 0.058624
      phase1: 0.062164
      tilt0: 0.001343
      tilt1: 0.000079
      curve0: -0.001910
      curve1: -0.003613
      gibphase0: 2.890625
      gibphase1: 0.024002
      gibmag0: 0.004730
      gibmag1: -0.004017
  B:
    position: [1.5, 0.6, 2.5]
    look_at: [0, 0, 0]
    ootx_start_s: 0.1
    corrupt_frames: 0
    ootx:
      id: 0xF77E21F3
      fw_version: 0x6D06
      hw_version: 9
      unlock_count: 2
      accel_x: 10
      accel_y: 127
      accel_z: 1
      phase0: 0.022842
      phase1: 0.029099
      tilt0: -0.009453
      tilt1: -0.007851
      curve0: 0.002314
      curve1: 0.002054
      gibphase0: 1.810547
      gibphase1: -1.176758
      gibmag0: 0.020615
      gibmag1: -0.012276
object:                  # the tracker's object-config schema (docs/darkroom.md)
  id: demo
  positions: [
    [0.0117, 0.0300, 0.0947],
    [-0.0486, -0.0240, 0.0841],
    [0.0652, -0.0190, 0.0734],
    [-0.0404, 0.0665, 0.0628],
    [-0.0166, -0.0837, 0.0522],
    [0.0733, 0.0538, 0.0416],
    [-0.0945, 0.0103, 0.0309],
    [0.0646, -0.0736, 0.0203]]
  normals: [
    [0.1165, 0.2997, 0.9469],
    [-0.4857, -0.2397, 0.8406],
    [0.6517, -0.1897, 0.7344],
    [-0.4040, 0.6650, 0.6281],
    [-0.1659, -0.8367, 0.5219],
    [0.7331, 0.5384, 0.4156],
    [-0.9454, 0.1027, 0.3094],
    [0.6463, -0.7355, 0.2031]]
  channels: [0, 1, 2, 3, 4, 5, 6, 7]   # the SoC's sensor inputs
trajectory:              # keyframes (object frame -> world); eased in and out between them
  - {t: 0.0, position: [0, 0, 0]}
  - {t: 3.4, position: [0, 0, 0]}      # at rest while both OOTX frames arrive (~3.1 s)
  - {t: 4.0, position: [0.06, 0.03, 0.02], rotation_deg: [8, 20, 0]}
  - {t: 4.6, position: [-0.03, 0.0, 0.04], rotation_deg: [-6, -10, 5]}
