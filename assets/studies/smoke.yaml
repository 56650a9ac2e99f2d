# CI smoke study: 2 report seeds × 10 s of the default scenario (about 1 min per cell on 2 cores; a killed worker's cell is tried once more).
name: smoke
description: 2 report seeds × 10 s of the default scenario, every method, no images
scenarios: [default]
seeds: ["1000-1001"]
options:
  duration: 10
  dataset: none     # no images: metrics, trajectories and the small CSVs only
max_attempts: 2
