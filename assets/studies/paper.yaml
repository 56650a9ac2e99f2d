# The paper's fault experiment and the default scenario, 10 report seeds each, full length, no images.
name: paper
description: paper (400 s, ramp and step GPS faults) and default (125 s), 10 report seeds each, every method, no images
scenarios: [paper, default]
seeds: ["1000-1009"]
options:
  dataset: none
max_attempts: 2
