"""`generate`: fly a scenario in the simulator and write its dataset (EuRoC + TUM).

A composition of the rig (`skytwin.flight.rig.Rig`) and one sink, the dataset writer. Plain generation
flies on truth (the controller reads the simulator state): it makes datasets, not twin experiments. The
"real" vehicle has the scenario's true parameter errors and wind (`vehicle.truth.draw_truth`); its
controller is built from the nominal parameters, as a real one is.

Every sensor samples exactly on physics steps (800 Hz): IMU 100/200/400 Hz (+ ground truth at the IMU
rate), magnetometer and barometer, GPS 1 Hz, RGB-D 20 Hz. The camera is mounted per `camera.pitch_down_deg`
and `camera.translation_body_m`; its motion during the exposure goes to the effects.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from skytwin.core.errors import DatasetError
from skytwin.core.scenario import Scenario, load_scenario

log = logging.getLogger(__name__)
STAGES = ("setup", "physics", "sensors", "render", "effects", "write_wait", "encode", "disk", "finalize")


@dataclass
class GenerateResult:
    """What `generate` did: the dataset path, counts, and the split per stage [s].

    setup, physics (simulator + controller + trajectory), sensors (IMU/GPS/mag/baro + truth rows),
    render (GL), effects (colour pipeline + depth model), write_wait (main thread blocked on the encoder
    pool) and finalize are main-thread wall time; encode and disk are summed over the encoder threads.
    """

    out: Path
    scenario: Scenario
    duration_s: float
    wall_s: float
    stages: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second (≥ 1 is faster than real time)."""
        return self.duration_s / self.wall_s if self.wall_s > 0 else math.inf

    def summary(self) -> str:
        split = ", ".join(f"{k} {v:.1f} s" for k, v in self.stages.items())
        return (f"{self.out}: {self.duration_s:g} s simulated in {self.wall_s:.1f} s wall "
                f"(real-time factor {self.real_time_factor:.2f}); {split}")


def _prepared(scenario: Scenario | str | Path, out, duration_s, seed, force: bool) -> tuple[Scenario, float]:
    """The scenario truncated/reseeded, and its planned length [s]; refuses an existing `out` early."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if Path(out).exists() and not force:  # fail before the expensive set-up (the writer checks again)
        raise DatasetError(f"{Path(out).absolute()}: already exists; pass --force to replace it")
    return scenario.with_overrides(duration_s=duration_s, seed=seed), scenario.duration_s


def generate(scenario: Scenario | str | Path, out: str | Path, *, duration_s: float | None = None,
             seed: int | None = None, force: bool = False, progress: bool = True,
             camera: bool | None = None, encode_workers: int = 2, playground=None,
             effect_params=None, sinks=()) -> GenerateResult:
    """Fly `scenario` and write its dataset to `out` (atomically; refuses an existing `out` unless `force`).

    `duration_s` truncates the scenario (events keep their absolute times); `seed` replaces its seed.
    `camera=False` skips rendering (IMU/GPS/mag/baro/truth only); None follows `scenario.camera.enabled`.
    `playground` (a `skytwin.scene.playground.Playground`) replaces `build_playground(scenario.scene.seed)`,
    e.g. a time-of-day or colour variant; `effect_params` (`skytwin.render.effects.EffectParams`) replaces
    the camera's default constants (exposure, noise). Both None = today's output, byte for byte. `sinks`
    get the same streams as the dataset writer (e.g. an online estimator fed while the dataset is written).
    """
    from skytwin.flight.pacing import progress_bar
    from skytwin.flight.rig import Rig
    from skytwin.flight.sinks import DatasetSink
    from skytwin.io.writer import DatasetWriter

    wall0 = time.perf_counter()
    scenario, planned_s = _prepared(scenario, out, duration_s, seed, force)
    rig = Rig.build(scenario, playground=playground, effect_params=effect_params,
                    camera=scenario.camera.enabled if camera is None else camera)
    if rig.trajectory.duration_s > planned_s + 1e-9:
        log.warning("trajectory %r lasts %.1f s; scenario %r stops it at %.1f s", rig.trajectory.name,
                    rig.trajectory.duration_s, scenario.name, planned_s)
    driver = rig.driver()
    writer = DatasetWriter(out, rig.dataset_meta(), force=force, encode_workers=encode_workers)
    setup_s = time.perf_counter() - wall0
    bar = progress_bar(progress, scenario.name, round(scenario.duration_s, 3), "sim-s", leave=None)
    step = 1.0 / scenario.camera.rate_hz
    rig.wire(driver, [DatasetSink(writer, rig.sensors.imu), *sinks],
             on_camera_tick=lambda t: bar.update(min(step, bar.total - bar.n)))
    try:
        loop0 = time.perf_counter()
        driver.run_until(scenario.duration_s)
        path = rig.finish(driver)
        loop_s = time.perf_counter() - loop0
    except BaseException:
        rig.abort()
        raise
    finally:
        bar.close()
        rig.close()
    stats = writer.stats
    stages = {"setup": setup_s, **rig.stages}
    stages["physics"] = loop_s - sum(rig.stages.values()) - stats.finalize_s
    stages["encode"], stages["disk"], stages["finalize"] = stats.encode_s, stats.disk_s, stats.finalize_s
    result = GenerateResult(path, scenario, scenario.duration_s, time.perf_counter() - wall0,
                            {k: stages[k] for k in STAGES}, dict(stats.counts))
    log.info("%s", result.summary())
    return result
