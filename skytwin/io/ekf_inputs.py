"""The twin EKF's inputs, step by step, as one compressed NumPy archive (`NAME.inputs.npz`).

A flight's twin EKF sees, per step: the measurement (`PoseEstimate` or none), the twin's increment
(`TwinStep`: its prediction and the state it was re-synchronised to), the step's time, the VIO's body
velocity and the barometer samples since the previous step. Recorded exactly (float64), they let
`skytwin twin replay` run the same filter again in seconds, with other options, and reproduce the flight's
own output when the options are unchanged. The filter's options go in as JSON (`options`).

Arrays (N steps; NaN where a step had no such input, `has_*` saying which):
    step_t (N) · has_z, z_t, z_p (N×3), z_q (N×4), z_cov (N×6×6), has_z_v, z_v, z_status
    has_twin, pred_* (as z_*), has_base, base_* (as z_*) · has_vb, vb (N×3)
    baro_count (N), baro_t, baro_p, baro_temp (M samples in step order)
    contact_count (N), contact_t, contact_h (ground contacts in step order; absent in older recordings)
    range_count (N), range_t, range_m, range_sigma, range_points (ground ranges in step order; absent in older
    recordings)
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from skytwin.core.errors import DatasetError
from skytwin.core.measurements import BaroSample, GroundContact, GroundRange, PoseEstimate

#: one recorded step, as `TwinEkf.step` takes it: (measurement, twin, t, body velocity, barometer samples); `twin`
#: is anything with `prediction` and `base` when written (a `TwinStep`), a (prediction, base) pair when read
Step = tuple


def _pose_arrays(poses: list[PoseEstimate | None], prefix: str) -> dict[str, np.ndarray]:
    n = len(poses)
    out = {f"has_{prefix}": np.array([p is not None for p in poses], dtype=bool),
           f"{prefix}_t": np.full(n, np.nan), f"{prefix}_p": np.full((n, 3), np.nan),
           f"{prefix}_q": np.full((n, 4), np.nan), f"{prefix}_cov": np.full((n, 6, 6), np.nan),
           f"has_{prefix}_v": np.zeros(n, dtype=bool), f"{prefix}_v": np.full((n, 3), np.nan),
           f"{prefix}_status": np.array([p.status if p is not None else "" for p in poses], dtype=str)}
    for i, p in enumerate(poses):
        if p is None:
            continue
        out[f"{prefix}_t"][i] = p.t
        out[f"{prefix}_p"][i] = p.position_world
        out[f"{prefix}_q"][i] = p.quat_wxyz
        out[f"{prefix}_cov"][i] = p.covariance
        if p.velocity_world is not None:
            out[f"has_{prefix}_v"][i] = True
            out[f"{prefix}_v"][i] = p.velocity_world
    return out


def _poses(data, prefix: str) -> list[PoseEstimate | None]:
    has, has_v = data[f"has_{prefix}"], data[f"has_{prefix}_v"]
    t, p, q, cov, v, status = (data[f"{prefix}_{k}"] for k in ("t", "p", "q", "cov", "v", "status"))
    return [PoseEstimate(float(t[i]), p[i], q[i], cov[i], v[i] if has_v[i] else None, str(status[i]))
            if has[i] else None for i in range(len(has))]


def write_ekf_inputs(path: str | Path, steps: list[Step], options_json: str) -> None:
    """Write the steps and the options atomically (a reader sees the old file or the whole new one)."""
    from skytwin.io.atomic import write_bytes_atomic

    measurements = [s[0] for s in steps]
    predictions = [s[1].prediction if s[1] is not None else None for s in steps]
    bases = [s[1].base if s[1] is not None else None for s in steps]
    arrays = {"options": np.array(options_json), "step_t": np.array([np.nan if s[2] is None else s[2] for s in steps]),
              **_pose_arrays(measurements, "z"), **_pose_arrays(predictions, "pred"), **_pose_arrays(bases, "base"),
              "has_twin": np.array([s[1] is not None for s in steps], dtype=bool),
              "has_vb": np.array([s[3] is not None for s in steps], dtype=bool),
              "vb": np.array([np.full(3, np.nan) if s[3] is None else s[3] for s in steps]).reshape(-1, 3),
              "baro_count": np.array([sum(isinstance(b, BaroSample) for b in s[4]) for s in steps], dtype=np.int64),
              "contact_count": np.array([sum(isinstance(b, GroundContact) for b in s[4]) for s in steps],
                                        dtype=np.int64),
              "range_count": np.array([sum(isinstance(b, GroundRange) for b in s[4]) for s in steps], dtype=np.int64)}
    samples = [b for s in steps for b in s[4] if isinstance(b, BaroSample)]
    contacts = [b for s in steps for b in s[4] if isinstance(b, GroundContact)]
    ranges = [b for s in steps for b in s[4] if isinstance(b, GroundRange)]
    arrays.update(baro_t=np.array([b.t for b in samples]), baro_p=np.array([b.pressure_pa for b in samples]),
                  baro_temp=np.array([b.temperature_c for b in samples]),
                  contact_t=np.array([c.t for c in contacts]), contact_h=np.array([c.height_m for c in contacts]),
                  range_t=np.array([r.t for r in ranges]), range_m=np.array([r.range_m for r in ranges]),
                  range_sigma=np.array([r.sigma_m for r in ranges]),
                  range_points=np.array([r.points for r in ranges], dtype=np.int64))
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    write_bytes_atomic(path, buffer.getvalue())


def read_ekf_inputs(path: str | Path) -> tuple[list[Step], dict]:
    """The steps and the options (a dict) of a recording (`Step`); DatasetError if it is not one."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            options = json.loads(str(data["options"]))
            measurements, predictions, bases = _poses(data, "z"), _poses(data, "pred"), _poses(data, "base")
            has_twin, has_vb, vb, step_t = data["has_twin"], data["has_vb"], data["vb"], data["step_t"]
            counts = data["baro_count"]
            baro = [BaroSample(float(t), float(p), float(c))
                    for t, p, c in zip(data["baro_t"], data["baro_p"], data["baro_temp"], strict=True)]
            contact_counts = data["contact_count"] if "contact_count" in data else np.zeros(len(counts), int)
            contacts = [GroundContact(float(t), float(h)) for t, h in
                        zip(data["contact_t"], data["contact_h"], strict=True)] if "contact_t" in data else []
            range_counts = data["range_count"] if "range_count" in data else np.zeros(len(counts), int)
            ranges = [GroundRange(float(t), float(m), float(s), int(n)) for t, m, s, n in
                      zip(data["range_t"], data["range_m"], data["range_sigma"], data["range_points"], strict=True)] \
                if "range_t" in data else []
    except (OSError, KeyError, ValueError) as error:
        raise DatasetError(f"{path}: not a twin EKF input recording ({error})") from None
    steps, start, start_contact, start_range = [], 0, 0, 0
    for i, (count, n_contacts, n_ranges) in enumerate(zip(counts.tolist(), contact_counts.tolist(),
                                                          range_counts.tolist(), strict=True)):
        twin = (predictions[i], bases[i]) if has_twin[i] else None
        samples = (*baro[start:start + count], *ranges[start_range:start_range + n_ranges],
                   *contacts[start_contact:start_contact + n_contacts])
        steps.append((measurements[i], twin, None if np.isnan(step_t[i]) else float(step_t[i]),
                      vb[i].copy() if has_vb[i] else None, samples))
        start += count
        start_contact += n_contacts
        start_range += n_ranges
    return steps, options


def recorded_ground_ranges(path: str | Path) -> list[GroundRange]:
    """The depth camera's ground ranges a flight measured, from its twin EKF input recording (`path`): the robust
    graph had them in flight, and a dataset does not hold them. None recorded (or no recording at all, as in
    runs without a twin EKF): an empty list."""
    if not Path(path).is_file():
        return []
    steps, _options = read_ekf_inputs(path)
    return [sample for step in steps for sample in step[4] if isinstance(sample, GroundRange)]
