# Flight through camera faults: the paper's GPS faults plus blackout, over- and underexposed and featureless
# camera windows (the `camera-faults` scenario, 400 s), 10 report seeds, every method, no images. The target:
# the twin EKF's largest error in the camera-fault windows at most 0.5x gps_vo_imu's
# (`benchmarks/study_targets.py STUDY`, "twin/gps_vo_imu in camera-fault windows (max)").
name: camera-faults
description: camera-faults (400 s, GPS and camera faults), 10 report seeds, every method, no images
scenarios: [camera-faults]
seeds: ["1000-1009"]
options:
  dataset: none
max_attempts: 2
