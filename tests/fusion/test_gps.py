"""GPS loading: ENU conversion, origin choice, malformed rows skipped with counts or a clear error."""

from __future__ import annotations

import logging
import shutil

import numpy as np
import pymap3d
import pytest

from skytwin.core.errors import FusionError
from skytwin.fusion.gps import load_gps
from skytwin.io.euroc import EurocReader

HEADER = "#timestamp [ns],latitude [deg],longitude [deg],altitude [m],eph [m],epv [m],hdop,num_sats,fix_type\n"


def _copy_gps_only(src, dst):
    (dst / "mav0").mkdir(parents=True)
    shutil.copytree(src / "mav0" / "gps0", dst / "mav0" / "gps0")
    shutil.copytree(src / "mav0" / "imu0", dst / "mav0" / "imu0")
    return dst


def test_enu_matches_pymap3d_at_the_sensor_yaml_origin(nocam_dataset):
    reader = EurocReader(nocam_dataset)
    track, report = load_gps(reader)
    fixes = reader.gps()
    assert report.used == len(fixes) == len(track) and not report.dropped
    o = reader.origin
    e, n, u = pymap3d.geodetic2enu(fixes[5].latitude_deg, fixes[5].longitude_deg, fixes[5].altitude_m,
                                   o["latitude"], o["longitude"], o["altitude"])
    np.testing.assert_allclose(track.enu[5], [e, n, u], atol=1e-9)
    np.testing.assert_allclose(track.sigma[5], [fixes[5].eph_m, fixes[5].eph_m, fixes[5].epv_m])
    assert report.origin_source == "gps0/sensor.yaml"


def test_origin_falls_back_to_the_first_usable_fix(nocam_dataset, tmp_path):
    ds = _copy_gps_only(nocam_dataset, tmp_path / "ds")
    (ds / "mav0" / "gps0" / "sensor.yaml").write_text("rate_hz: 1.0\n")
    track, report = load_gps(EurocReader(ds))
    np.testing.assert_allclose(track.enu[0], 0.0, atol=1e-9)
    assert "first usable fix" in report.origin_source


def test_malformed_rows_are_skipped_and_counted(nocam_dataset, tmp_path, caplog):
    ds = _copy_gps_only(nocam_dataset, tmp_path / "ds")
    path = ds / "mav0" / "gps0" / "data.csv"
    lines = path.read_text().splitlines(keepends=True)
    good = lines[1:]
    bad = [
        "2500000000,47.3769,8.5417\n",  # missing columns
        "2600000000,nan,8.5417,408.0,2.12,3.6,0.8,14,3\n",  # NaN
        "2700000000,95.0,8.5417,408.0,2.12,3.6,0.8,14,3\n",  # latitude out of range
        "1500000000,47.3769,8.5417,408.0,2.12,3.6,0.8,14,3\n",  # timestamp backwards (after t=2.8)
        "5500000000,47.3769,8.5417,408.0,2.12,3.6,0.8,0,0\n",  # fix_type 0 (between t = 5 s and 6 s)
    ]
    text = [HEADER, *good[:3], *bad[:3], *good[3:4], bad[3], *good[4:6], bad[4], *good[6:]]
    # good[3] is t = 3 s: the backwards row comes after it, and time going backwards is refused, naming it
    path.write_text("".join(text))
    with pytest.raises(FusionError, match=r"gps0/data\.csv:9: time goes backwards"):
        load_gps(EurocReader(ds))
    text.remove(bad[3])
    path.write_text("".join(text))
    with caplog.at_level(logging.WARNING):
        track, report = load_gps(EurocReader(ds))
    assert report.used == len(good)
    assert len(report.dropped) == 4
    counts = report.counts()
    assert counts == {"malformed row": 3, "fix_type below 2": 1}
    assert "4 skipped" in report.message()
    assert any("4 skipped" in r.message for r in caplog.records)
    assert any("gps0/data.csv: skipped 3 rows (3 malformed" in r.message for r in caplog.records)
    assert (np.diff(track.t) > 0).all()


def test_nothing_usable_left_is_a_clear_error(nocam_dataset, tmp_path):
    ds = _copy_gps_only(nocam_dataset, tmp_path / "ds")
    (ds / "mav0" / "gps0" / "data.csv").write_text(
        HEADER + "0,47.3769,8.5417,408.0,2.12,3.6,0.8,3,0\n1000000000,nan,8.5,408,2,3,1,9,3\n")
    with pytest.raises(FusionError, match="no usable GPS fix left .*2 skipped"):
        load_gps(EurocReader(ds))
