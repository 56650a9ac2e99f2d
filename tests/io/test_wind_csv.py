"""trajectories/wind.csv: its exact header, an exact round trip, refused bad values, the truth table's reader."""

from __future__ import annotations

import numpy as np
import pytest

from skytwin.core.errors import DatasetError
from skytwin.core.measurements import WindEstimate
from skytwin.io.truth import TruthReader
from skytwin.io.wind_csv import read_wind_csv, wind_estimates, write_wind_csv

HEADER = "#timestamp [ns],w_x [m s^-1],w_y [m s^-1],w_z [m s^-1],var_x,var_y,var_z"


def test_round_trip_is_exact_and_the_header_is_the_contract(tmp_path) -> None:
    rng = np.random.default_rng(1)
    est = [WindEstimate(0.1 * k, rng.normal(size=3), np.diag(rng.uniform(0.01, 2.0, 3))) for k in range(1, 30)]
    path = tmp_path / "wind.csv"
    write_wind_csv(path, est)
    assert path.read_text().splitlines()[0] == HEADER
    assert [p.name for p in tmp_path.iterdir()] == ["wind.csv"]  # the atomic write leaves no temporary file
    back = wind_estimates(read_wind_csv(path))
    assert len(back) == len(est)
    for a, b in zip(est, back, strict=True):
        assert b.t == pytest.approx(a.t, abs=1e-9)
        assert np.array_equal(a.wind_world, b.wind_world) and np.array_equal(a.variance, b.variance)


def test_non_finite_estimates_and_bad_rows_are_refused(tmp_path) -> None:
    with pytest.raises(DatasetError, match="non-finite"):
        write_wind_csv(tmp_path / "w.csv", [WindEstimate(1.0, [np.nan, 0, 0], np.eye(3))])
    bad = tmp_path / "bad.csv"
    bad.write_text(HEADER + "\n100000000,1.0,2.0,0.0,0.1,0.1\n")
    with pytest.raises(DatasetError, match="bad.csv:2"):
        read_wind_csv(bad)


def test_truth_reader_reads_the_wind_or_says_there_is_none(tmp_path) -> None:
    assert TruthReader(tmp_path).wind() is None
    (tmp_path / "truth").mkdir()
    (tmp_path / "truth" / "wind.csv").write_text("#timestamp [ns],w_x [m s^-1],w_y [m s^-1],w_z [m s^-1]\n"
                                                 "0,1.0,2.0,0.0\n10000000,1.5,2.0,0.0\n")
    table = TruthReader(tmp_path).wind()
    assert table.t.tolist() == [0.0, 0.01] and table.wind_world[1].tolist() == [1.5, 2.0, 0.0]
