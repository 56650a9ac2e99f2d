"""The flight as a library: a `Rig` built from a scenario emits timestamped measurements to sinks; `generate`,
the closed loop of `skytwin run` and the stand-in twin flight are short compositions of it."""
