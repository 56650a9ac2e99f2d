# Estimator mismatch: the generator's GPS and IMU errors varied while every estimator keeps its defaults (a
# generic receiver's error split, the IMU datasheet's noise). benchmarks/mismatch.py then re-runs the fusion of each finished
# cell's fusion with the generator's true model beside the defaults, on the same recorded flight.
name: mismatch
description: default scenario, the GPS error's correlation time, white share and reported sigma and the IMU noise varied, 3 report seeds, no images
scenarios:
  - {label: base, scenario: default}
  - {label: tau10, scenario: default, options: {gps.bias_tau_s: 10}}
  - {label: tau300, scenario: default, options: {gps.bias_tau_s: 300}}
  - {label: share0.5, scenario: default, options: {gps.white_fraction: 0.5}}
  - {label: sigma-x2, scenario: default, options: {gps.reported_sigma_scale: 0.5}}
  - {label: sigma-x0.5, scenario: default, options: {gps.reported_sigma_scale: 2.0}}
  - {label: imu-x2, scenario: default, options: {imu.gyro_noise_density: 1.746e-4, imu.accel_noise_density: 4.7e-3}}
seeds: ["1000-1002"]
options:
  dataset: none
max_attempts: 2
