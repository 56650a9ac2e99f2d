# The paper's fault experiment (Fig. 16: gradual east fault 0.05 m/s over 50–150 s, sudden 10 m east fault over
# 250–350 s, of 400 s) with camera faults of every kind: some alone, some while the GPS is faulty.
name: camera-faults
description: the paper's GPS faults plus blackout, over-/underexposure and featureless camera windows over 400 s
seed: 0
duration_s: 400.0
trajectory:
  kind: laps_figure8
  altitude_m: [3.0, 8.0]
  speed_m_s: 3.0
  laps: 4
  track_straight_m: 30.0
  track_radius_m: 10.0
gps:
  faults:
    - {kind: ramp, axis: east, t_start_s: 50.0, t_end_s: 150.0, magnitude: 0.05}  # m/s, 5 m at the end
    - {kind: step, axis: east, t_start_s: 250.0, t_end_s: 350.0, magnitude: 10.0} # m
camera_faults:
  - {kind: overexposed, t_start_s: 30.0, t_end_s: 36.0, magnitude: 0.8}    # into the sun, GPS still fine
  - {kind: featureless, t_start_s: 100.0, t_end_s: 112.0, magnitude: 1.0}  # fog, during the gradual GPS fault
  - {kind: underexposed, t_start_s: 180.0, t_end_s: 190.0, magnitude: 0.7} # a shadowed stretch
  - {kind: blackout, t_start_s: 290.0, t_end_s: 293.0, magnitude: 1.0}     # lens covered, during the sudden GPS fault
  - {kind: featureless, t_start_s: 370.0, t_end_s: 380.0, magnitude: 0.6}  # a smeared lens, partly washed out
# the paper scenario's twin EKF parameters (skytwin.fusion.twin_ekf.TwinEkfOptions)
twin_ekf:
  q_position_sigma_m: 0.02
  q_position_beta_hz: 0.1
  q_velocity_sigma_m_s: 0.5
  q_velocity_beta_hz: 0.1
  q_attitude_sigma_rad: 0.05
  q_attitude_beta_hz: 0.1
  r_model: estimate
  r_floor_m: 0.7
  gate_p: 0.999
  cusum_k: 0.75
  cusum_h: 10.0
