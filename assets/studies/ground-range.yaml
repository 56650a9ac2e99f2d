# The depth camera's ground ranges in the twin EKF: paper and default, report seeds 1010-1014, no images.
name: ground-range
description: paper (400 s) and default (125 s), report seeds 1010-1014, every method, no images, with the ground ranges
scenarios: [paper, default]
seeds: ["1010-1014"]
options:
  dataset: none
max_attempts: 2
