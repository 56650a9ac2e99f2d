"""A bad `vio --config` key is blamed on the config file, a bad dataset value on the dataset."""

from __future__ import annotations

import pytest

from skytwin.app import cli
from skytwin.core.errors import ConfigError
from skytwin.io.euroc import EurocReader
from skytwin.vio.options import VioConfig

IMU_YAML = "sensor_type: imu\nrate_hz: 200.0\ngyroscope_noise_density: 8.73e-05\n"


@pytest.fixture
def dataset(tmp_path):
    imu = tmp_path / "ds" / "mav0" / "imu0"
    imu.mkdir(parents=True)
    (imu / "sensor.yaml").write_text(IMU_YAML)
    (imu / "data.csv").write_text("#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z\n0,0,0,0,0,0,9.8\n")
    return tmp_path / "ds"


def test_an_unknown_config_key_names_the_config_file(dataset, tmp_path, capsys):
    config = tmp_path / "vio.yaml"
    config.write_text("frontend:\n  no_such_option: 3\n")
    rc = cli.main(["vio", str(dataset), "--out", str(tmp_path / "v.txt"), "--config", str(config),
                   "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and f"--config {config}" in err and "no_such_option" in err
    assert "sensor.yaml" not in err and len(err.splitlines()) == 1


def test_a_bad_dataset_value_still_names_the_dataset(dataset):
    (dataset / "mav0" / "imu0" / "sensor.yaml").write_text(IMU_YAML.replace("8.73e-05", "-1.0"))
    with pytest.raises(ConfigError, match=r"imu0/cam0 sensor\.yaml"):
        VioConfig.from_euroc(EurocReader(dataset), overrides_source="--config c.yaml", mode="vio")


def test_a_non_mapping_config_is_refused(dataset, tmp_path, capsys):
    config = tmp_path / "vio.yaml"
    config.write_text("- 1\n- 2\n")
    rc = cli.main(["vio", str(dataset), "--out", str(tmp_path / "v.txt"), "--config", str(config)])
    assert rc == 2 and "expected a YAML mapping" in capsys.readouterr().err
