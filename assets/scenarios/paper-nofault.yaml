# The paper's flight (400 s of laps and figure-eights) with no GPS fault: what the twin EKF does when nothing
# is wrong. Its lifecycle target: at most 1 drift alarm over 9 flights (1 h) and no hold longer than 10 s.
name: paper-nofault
description: the paper's 400-s flight with no GPS fault (false alarms and holds of the twin EKF)
seed: 0
duration_s: 400.0
trajectory:
  kind: laps_figure8
  altitude_m: [3.0, 8.0]
  speed_m_s: 3.0
  laps: 4           # ~4 × (loop + figure-eight) fills the 400 s
  track_straight_m: 30.0
  track_radius_m: 10.0
gps:
  faults: []
# The twin EKF's parameters (skytwin.fusion.twin_ekf.TwinEkfOptions; the closed loop's defaults otherwise):
# Q in the paper's eq. 19 form (σ, β per block), R = the estimate's covariance with a floor, the χ² gate
# and the CUSUM / windowed-NIS drift detector.
twin_ekf:
  q_position_sigma_m: 0.02
  q_position_beta_hz: 0.1
  q_velocity_sigma_m_s: 0.5
  q_velocity_beta_hz: 0.1
  q_attitude_sigma_rad: 0.05
  q_attitude_beta_hz: 0.1
  r_model: estimate
  gate_p: 0.999
  cusum_k: 0.75
  cusum_h: 10.0
