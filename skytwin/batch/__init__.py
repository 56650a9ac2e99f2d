"""Domain randomisation and batch dataset generation.

- `spec`: the pydantic batch spec (base scenario, a range or choices per knob, count, base seed).
- `variation`: `plan_sequence(spec, base, index)` → a `SequencePlan` (concrete Scenario + scene and
  camera settings), deterministic per sequence seed.
- `sun`: time of day → sun direction and the baked light's colours.
- `checksums`, `manifest`: per-sequence SHA256SUMS and tree digests; the atomic, resumable manifest.
- `executors`: local processes (concurrent.futures) or Ray tasks, behind one small interface.

The driver that runs the simulator for each sequence is `skytwin.batch.runner.generate_batch`.
"""
