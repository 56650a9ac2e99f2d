"""fusion/ sees only sensors: it never imports the simulator (scene, vehicle) nor the truth reader."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import skytwin.fusion

FORBIDDEN = ("skytwin.scene", "skytwin.vehicle", "skytwin.io.truth", "skytwin.render")


def test_no_forbidden_imports_in_the_source():
    folder = Path(skytwin.fusion.__file__).parent
    for path in folder.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert not name.startswith(FORBIDDEN), f"{path.name} imports {name}"


def test_importing_the_fusers_loads_no_simulator_module():
    # (skytwin.io's __init__ itself imports skytwin.io.truth, so only the simulator packages are checked here)
    simulator = ("skytwin.scene", "skytwin.vehicle", "skytwin.render")
    code = ("import sys, skytwin.fusion.run; "
            f"bad = [m for m in sys.modules if m.startswith({simulator!r})]; print(bad); assert not bad")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_fusers_gps_error_model_is_not_the_generators():
    """Every fuser's default GPS error split is a generic receiver's, shared, and never the simulator's own
    constants (an estimator handed the generator's noise model would be scored on an inverse crime)."""
    from skytwin.core.scenario import GpsConfig
    from skytwin.core.twin_ekf_options import TwinEkfOptions
    from skytwin.fusion.options import (
        GENERIC_GPS_BIAS_SHARE,
        GENERIC_GPS_BIAS_TAU_S,
        GpsImuOptions,
        PoseGraphOptions,
    )

    generator = GpsConfig()
    for options in (GpsImuOptions(), PoseGraphOptions()):
        assert (options.gps_bias_fraction, options.gps_bias_tau_s) == (GENERIC_GPS_BIAS_SHARE, GENERIC_GPS_BIAS_TAU_S)
    twin = TwinEkfOptions()
    for share, tau in ((GENERIC_GPS_BIAS_SHARE, GENERIC_GPS_BIAS_TAU_S),
                       (1.0 - twin.gps_white_fraction, twin.gps_bias_tau_s)):
        assert share != 1.0 - generator.white_fraction and tau != generator.bias_tau_s
