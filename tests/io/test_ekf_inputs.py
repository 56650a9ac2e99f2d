"""The twin EKF's input recording: a round trip keeps every value and every absence."""

from __future__ import annotations

import numpy as np
import pytest

from skytwin.core.errors import DatasetError
from skytwin.core.measurements import BaroSample, GroundContact, GroundRange, PoseEstimate
from skytwin.fusion.twin_ekf import TwinStep
from skytwin.io.ekf_inputs import read_ekf_inputs, recorded_ground_ranges, write_ekf_inputs


def _pose(t: float, velocity: bool = True, status: str = "ok") -> PoseEstimate:
    rng = np.random.default_rng(int(t * 10))
    return PoseEstimate(t, rng.standard_normal(3), np.array([1.0, 0.0, 0.0, 0.0]), np.diag(rng.random(6)),
                        rng.standard_normal(3) if velocity else None, status)


def test_a_round_trip_keeps_values_and_absences(tmp_path) -> None:
    steps = [(_pose(0.1), None, None, None, ()),
             (_pose(0.2, velocity=False, status="twin_fault"), TwinStep(_pose(0.2), None), None,
              np.array([1.0, 2.0, 3.0]), (BaroSample(0.15, 101000.0, 12.0), BaroSample(0.19, 100999.5),
                                          GroundRange(0.15, 3.25, 0.26, 4100))),
             (None, TwinStep(_pose(0.3), _pose(0.2)), 0.3, None, (BaroSample(0.25, 100998.0),
                                                                    GroundRange(0.25, 3.5, 0.28, 3900),
                                                                    GroundContact(0.27, 0.02)))]
    path = tmp_path / "x.inputs.npz"
    write_ekf_inputs(path, steps, '{"gate_p": 0.99}')
    back, options = read_ekf_inputs(path)
    assert options == {"gate_p": 0.99} and len(back) == 3
    for (z, twin, t, vb, baro), (z2, twin2, t2, vb2, baro2) in zip(steps, back, strict=True):
        assert (z is None) == (z2 is None) and t == t2 and baro == baro2
        assert (vb is None and vb2 is None) or np.array_equal(vb, vb2)
        pairs = [(z, z2)] + ([] if twin is None else [(twin.prediction, twin2[0]), (twin.base, twin2[1])])
        assert (twin is None) == (twin2 is None)
        for a, b in pairs:
            assert (a is None) == (b is None)
            if a is not None:
                assert a.t == b.t and a.status == b.status and (a.velocity_world is None) == (b.velocity_world is None)
                for x, y in ((a.position_world, b.position_world), (a.quat_wxyz, b.quat_wxyz),
                             (a.covariance, b.covariance)):
                    assert np.array_equal(x, y)


def test_not_a_recording(tmp_path) -> None:
    bad = tmp_path / "bad.inputs.npz"
    bad.write_bytes(b"not an archive")
    with pytest.raises(DatasetError, match="not a twin EKF input recording"):
        read_ekf_inputs(bad)


def test_a_recording_from_before_ground_contacts_and_ranges_reads(tmp_path) -> None:
    path = tmp_path / "old.inputs.npz"
    write_ekf_inputs(path, [(_pose(0.1), None, None, None, (BaroSample(0.05, 101000.0),))], "{}")
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files if not k.startswith(("contact_", "range_"))}
    np.savez_compressed(path, **arrays)
    (step,), _ = read_ekf_inputs(path)
    assert step[4] == (BaroSample(0.05, 101000.0),)


def test_the_ground_ranges_of_a_recording_in_flight_order(tmp_path) -> None:
    ranges = [GroundRange(0.15, 3.25, 0.26, 4100), GroundRange(0.25, 3.5, 0.28, 3900)]
    steps = [(_pose(0.2), None, None, None, (BaroSample(0.15, 101000.0), ranges[0])),
             (_pose(0.3), None, None, None, (ranges[1], GroundContact(0.27, 0.02)))]
    path = tmp_path / "x.inputs.npz"
    write_ekf_inputs(path, steps, "{}")
    assert recorded_ground_ranges(path) == ranges
    assert recorded_ground_ranges(tmp_path / "absent.inputs.npz") == []
