# Tight figure-eights at 5 m/s needing 30° of tilt (the aggressive profile): large rates for the
# IMU, motion blur for the camera.
name: aggressive
description: fast figure-eights at 5 m/s with 30° tilt, 3-8 m
seed: 0
duration_s: 85.0
trajectory:
  kind: aggressive
  altitude_m: [3.0, 8.0]
  speed_m_s: 5.0
  laps: 2
  tilt_deg: 30.0
wind:
  mean_speed_m_s: [2.0, 5.0]
  gust_sigma_horizontal_m_s: 1.2
  gust_sigma_vertical_m_s: 0.4
