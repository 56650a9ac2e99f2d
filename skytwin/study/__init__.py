"""Monte Carlo studies: many `skytwin run` cells (scenario × seed), aggregated with confidence intervals.

spec (what to run), seeds (tuning vs report seeds), cell (one run in a worker), runner (the resumable
driver), stats and aggregate (numbers), series and report (figures, study.md/html). Nothing here imports
skytwin.app: a cell is a `skytwin run` subprocess.
"""
