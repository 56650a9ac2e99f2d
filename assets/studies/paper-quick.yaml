# The paper's fault experiment and the default scenario, 5 report seeds each, full length, no images.
name: paper-quick
description: paper (400 s, ramp and step GPS faults) and default (125 s), 5 report seeds each, every method, no images
scenarios: [paper, default]
seeds: ["1000-1004"]
options:
  dataset: none
max_attempts: 2
