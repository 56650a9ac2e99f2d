# The twin EKF's fault lifecycle over report seeds: the paper's faults (400 s), the default scenario (125 s)
# and the fault-free paper flight, each with the twin EKF on the raw GPS fixes. The targets: the twin within
# 0.3x the naive graph and 1.0x gps_vo_imu inside the fault windows, 1.05x gps_vo_imu outside them, fixes
# accepted again within 15 s of each window's end, and on the fault-free flights at most one alarm and no hold
# longer than 10 s.
name: lifecycle
description: paper, default and paper-nofault, 10 report seeds each, twin EKF on the raw GPS fixes, no images
scenarios: [paper, default, paper-nofault]
seeds: ["1000-1009"]
options:
  dataset: none
  measurement: gps_fixes
max_attempts: 2
