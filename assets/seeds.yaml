# Seed discipline. Tuning seeds are the ones parameters were chosen on; report seeds are the ones accuracy
# claims come from. `skytwin study` refuses to report on a tuning seed unless --allow-tuning-seeds is given
# (and then labels its study.json / study.md `tuning_seeds: true`). Entries are integers or "A-B" ranges
# (inclusive).
tuning: ["0-99"]
report: ["1000-1999"]
