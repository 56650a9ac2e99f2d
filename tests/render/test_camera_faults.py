"""Camera faults: the scenario list, the image transforms, cam0/faults.csv, and who reads it."""

import cv2
import numpy as np
import pytest
import yaml

from skytwin.core.config import validate
from skytwin.core.errors import ConfigError
from skytwin.core.scenario import CameraFaultConfig, Scenario, load_scenario
from skytwin.render.faults import apply_camera_fault


def _textured(seed: int = 0) -> np.ndarray:
    """A mid-grey image full of corners (random blocks, lightly blurred)."""
    rng = np.random.default_rng(seed)
    blocks = rng.integers(40, 200, (48, 64, 3), dtype=np.uint8)
    image = cv2.resize(blocks, (640, 480), interpolation=cv2.INTER_NEAREST)
    return cv2.GaussianBlur(image, (3, 3), 0)


def _orb(rgb: np.ndarray) -> int:
    """Corners ORB would start from (FAST, ORB's default threshold 20; uncapped)."""
    return len(cv2.FastFeatureDetector_create(20).detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), None))


def test_each_fault_hurts_the_image_as_named():
    image = _textured()
    base_mean, base_orb = image.mean(), _orb(image)
    assert base_orb > 500
    assert apply_camera_fault(image, "blackout", 1.0).max() == 0
    assert apply_camera_fault(image, "blackout", 0.5).mean() == pytest.approx(base_mean / 2, rel=0.02)
    over = apply_camera_fault(image, "overexposed", 1.0)
    assert (over == 255).mean() > 0.9
    under = apply_camera_fault(image, "underexposed", 1.0)
    assert under.mean() < base_mean / 6 and len(np.unique(under)) < 30
    assert _orb(apply_camera_fault(image, "featureless", 1.0)) < 0.1 * base_orb
    assert _orb(apply_camera_fault(image, "featureless", 0.3)) < base_orb  # partly washed out: fewer corners


def test_fault_schema_rejects_bad_input(tmp_path):
    for bad, words in (({"kind": "smoke", "t_start_s": 1, "t_end_s": 2}, "camera_faults.0.kind"),
                       ({"kind": "blackout", "t_start_s": 3, "t_end_s": 2}, "t_end_s"),
                       ({"kind": "blackout", "t_start_s": 1, "t_end_s": 2, "magnitude": 1.5}, "magnitude")):
        path = tmp_path / "bad.yaml"
        path.write_text(yaml.safe_dump({"name": "bad", "camera_faults": [bad]}))
        with pytest.raises(ConfigError, match=words):
            load_scenario(path)


def test_shipped_scenario_has_every_kind_and_the_paper_gps_faults():
    s = load_scenario("camera-faults")
    assert {f.kind for f in s.camera_faults} == {"blackout", "overexposed", "underexposed", "featureless"}
    paper = load_scenario("paper")
    assert s.gps.faults == paper.gps.faults and s.duration_s == paper.duration_s


def test_faults_land_in_their_window_and_in_faults_csv(tmp_path):
    from skytwin.eval.evaluate import scenario_info
    from skytwin.flight.generate import generate
    from skytwin.io.euroc import EurocReader
    from skytwin.io.truth import TruthReader

    data = load_scenario("hover").model_dump()
    data.update(duration_s=1.0, name="cam-faults", seed=3)
    clean = validate(Scenario, data, "test")
    data["camera_faults"] = [{"kind": "blackout", "t_start_s": 0.4, "t_end_s": 0.6, "magnitude": 1.0}]
    faulty = validate(Scenario, data, "test")
    a = list(EurocReader(generate(clean, tmp_path / "a", progress=False).out).frames())
    b_out = generate(faulty, tmp_path / "b", progress=False).out
    b = list(EurocReader(b_out).frames())
    assert len(a) == len(b) == 21
    for k, (fa, fb) in enumerate(zip(a, b, strict=True)):
        inside = 0.4 <= k / 20.0 < 0.6  # windows are in true exposure time; stamps are a few ms late
        if inside:
            assert fb.rgb.max() == 0 and fa.rgb.max() > 0
        else:
            assert np.array_equal(fa.rgb, fb.rgb)
        assert np.array_equal(fa.depth, fb.depth)  # the IR stereo depth is not affected
    text = (b_out / "mav0/cam0/faults.csv").read_text().splitlines()
    assert text == ["#t_start [s],t_end [s],kind,magnitude", "0.4,0.6,blackout,1.0"]
    assert TruthReader(b_out).camera_faults() == [CameraFaultConfig(kind="blackout", t_start_s=0.4, t_end_s=0.6)]
    assert (tmp_path / "a/mav0/cam0/faults.csv").read_text().splitlines() == ["#t_start [s],t_end [s],kind,magnitude"]
    assert scenario_info(TruthReader(b_out))["camera_faults"] == [[0.4, 0.6, "blackout", 1.0]]
