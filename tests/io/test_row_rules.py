"""One rule for every reader: skipped rows counted and logged with the file, duplicates dropped with a count,
time going backwards refused naming the first bad row (checked against every earlier row)."""

from __future__ import annotations

import logging
import shutil

import numpy as np
import pytest

from skytwin.core.errors import DatasetError
from skytwin.io.euroc import EurocReader
from skytwin.io.rowcheck import ordered_times
from skytwin.io.sensor_defaults import DEFAULTS, KEY_DEFAULTS
from skytwin.io.truth import TruthReader


@pytest.fixture
def dataset(synthetic_dataset, tmp_path):
    out = tmp_path / "ds"
    shutil.copytree(synthetic_dataset, out)
    return out


def _rewrite(path, edit):
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(edit(lines)))


def test_a_lenient_read_logs_its_skip_count_and_file(dataset, caplog):
    imu = dataset / "mav0" / "imu0" / "data.csv"
    _rewrite(imu, lambda lines: [lines[0], lines[1].replace(",", ",nan,", 1), *lines[2:-1], lines[-1][:10]])
    with caplog.at_level(logging.WARNING):
        samples = EurocReader(dataset, on_error="skip").imu()
    said = [r.getMessage() for r in caplog.records if "imu0/data.csv" in r.getMessage()]
    assert len(said) == 1 and "skipped 2 rows (2 malformed, 0 duplicates)" in said[0]
    assert len(samples) == len(imu.read_text().splitlines()) - 3


def test_duplicates_are_dropped_with_a_count(dataset, caplog):
    gps = dataset / "mav0" / "gps0" / "data.csv"
    _rewrite(gps, lambda lines: [*lines[:2], lines[1], *lines[2:]])
    with caplog.at_level(logging.WARNING):
        fixes = EurocReader(dataset).gps()
    assert len(fixes) == len(gps.read_text().splitlines()) - 2
    assert any("gps0/data.csv: skipped 1 rows (0 malformed, 1 duplicates)" in r.getMessage() for r in caplog.records)


def test_time_going_backwards_is_refused_against_every_earlier_row(dataset):
    imu = dataset / "mav0" / "imu0" / "data.csv"
    # lines 6 and 8 swapped: t5 t7 t6 t8 — a reader that dropped the one sample behind its neighbour (as
    # the IMU arrays did) kept t7 before t6
    def edit(lines):
        lines = list(lines)
        lines[5], lines[7] = lines[7], lines[5]
        return lines
    _rewrite(imu, edit)
    with pytest.raises(DatasetError, match=r"imu0/data\.csv:7: time goes backwards .* on line 6"):
        EurocReader(dataset, on_error="skip").imu()


def test_a_repeated_timestamp_with_other_values_is_refused(dataset):
    truth = dataset / "mav0" / "state_groundtruth_estimate0" / "data.csv"
    _rewrite(truth, lambda lines: [*lines[:3], lines[2].replace(",", ",1", 2), *lines[3:]])
    with pytest.raises(DatasetError, match=r"data\.csv:4: timestamp \d+ repeats line 3 with different values"):
        TruthReader(dataset).groundtruth()


def test_ordered_times_drops_duplicates_and_refuses_backwards(caplog):
    with caplog.at_level(logging.WARNING):
        assert ordered_times(np.array([0.0, 1.0, 1.0, 2.0]), "t.txt").tolist() == [0, 1, 3]
    assert "t.txt: skipped 1 rows" in caplog.text
    with pytest.raises(DatasetError, match="t.txt: time goes backwards at pose 4"):
        ordered_times(np.array([0.0, 3.0, 4.0, 1.0]), "t.txt")


def test_a_missing_imu_or_gps_sensor_yaml_is_warned_once_with_the_defaults(dataset, caplog):
    (dataset / "mav0" / "imu0" / "sensor.yaml").unlink()
    (dataset / "mav0" / "gps0" / "sensor.yaml").unlink()
    with caplog.at_level(logging.WARNING):
        for _ in range(2):
            reader = EurocReader(dataset)
            reader.sensor_yaml("imu0")
            reader.gps_latency_s  # noqa: B018 - reads gps0/sensor.yaml
    imu = [r.getMessage() for r in caplog.records if "imu0/sensor.yaml is missing" in r.getMessage()]
    gps = [r.getMessage() for r in caplog.records if "gps0/sensor.yaml is missing" in r.getMessage()]
    assert len(imu) == 1 and "gyroscope_noise_density 3e-4" in imu[0]
    assert len(gps) == 1 and "latency_s 0" in gps[0]


def test_the_defaults_named_are_the_ones_used():
    from skytwin.fusion.imu import ImuNoise

    noise = ImuNoise()
    for key, text in KEY_DEFAULTS["imu0"].items():
        assert float(text) == getattr(noise, key) and f"{key} {text}" in DEFAULTS["imu0"]


def test_a_non_numeric_sensor_yaml_value_names_the_file(dataset):
    path = dataset / "mav0" / "gps0" / "sensor.yaml"
    path.write_text(path.read_text().replace("latency_s: 0.1", "latency_s: soon"))
    with pytest.raises(DatasetError, match=r"gps0/sensor\.yaml: latency_s 'soon' is not"):
        EurocReader(dataset).gps_latency_s  # noqa: B018
