# A short flight whose GPS steps 10 m east at 8-14 s, so the twin EKF's fault path runs inside 20 s.
name: golden-step
description: 20 s of the default laps with a sudden 10 m east GPS step at 8-14 s
seed: 0
# the older, idealised rig: these hashes predate the calibration draw and the sensor realism
calibration: perfect
sensor_realism: off
duration_s: 20.0
trajectory:
  kind: laps_figure8
  altitude_m: [3.0, 8.0]
  speed_m_s: 3.5
  laps: 1
gps:
  faults:
    - {kind: step, axis: east, t_start_s: 8.0, t_end_s: 14.0, magnitude: 10.0}
