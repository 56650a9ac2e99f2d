"""EuRoC/ASL `sensor.yaml` files: writing ours, reading ours and other people's.

EuRoC writes T_BS as `{cols: 4, rows: 4, data: [16 numbers, row-major]}`; p_body = T_BS · p_sensor.
The reader also accepts a plain 4×4 nested list.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from skytwin.core.config import yaml_error_text
from skytwin.core.errors import DatasetError


def transform_to_yaml(T: np.ndarray) -> dict[str, Any]:
    """EuRoC's matrix form of a 4×4 transform."""
    T = np.asarray(T, dtype=float)
    return {"cols": 4, "rows": 4, "data": [float(v) for v in T.reshape(-1)]}


def transform_from_yaml(value: Any, source: str) -> np.ndarray:
    """A 4×4 transform from EuRoC's {cols, rows, data} or a nested list; DatasetError if malformed."""
    try:
        if isinstance(value, dict):
            data = np.asarray(value["data"], dtype=float)
            rows, cols = int(value.get("rows", 4)), int(value.get("cols", 4))
            T = data.reshape(rows, cols)
        else:
            T = np.asarray(value, dtype=float).reshape(4, 4)
    except (KeyError, TypeError, ValueError) as error:
        raise DatasetError(f"{source}: T_BS is not a 4×4 matrix ({error})") from None
    if T.shape != (4, 4) or not np.isfinite(T).all() or not np.allclose(T[3], [0, 0, 0, 1]):
        raise DatasetError(f"{source}: T_BS must be a finite 4×4 rigid transform, got {T.tolist()}")
    return T


class _Dumper(yaml.SafeDumper):
    """Block style, but short lists of numbers in flow style ([fx, fy, cx, cy])."""


def _represent_list(dumper: yaml.SafeDumper, data: list) -> yaml.Node:
    flow = all(isinstance(v, int | float) for v in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_Dumper.add_representer(list, _represent_list)


def dump_yaml(data: dict[str, Any], header: str | None = None) -> str:
    """Deterministic YAML text (insertion order kept), with an optional leading comment/directive line."""
    text = yaml.dump(data, Dumper=_Dumper, sort_keys=False, allow_unicode=True, width=200)
    return (header + "\n" if header else "") + text


def read_yaml(path: Path) -> dict[str, Any]:
    """A YAML mapping (tolerates OpenCV's `%YAML:1.0` first line); DatasetError if unreadable."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise DatasetError(f"{path}: cannot read ({error.strerror})") from None
    except UnicodeDecodeError as error:
        raise DatasetError(f"{path}: not UTF-8 text (byte {error.object[error.start]:#04x} at offset "
                           f"{error.start})") from None
    if text.startswith("%YAML:"):
        text = text.split("\n", 1)[1] if "\n" in text else ""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise DatasetError(f"{path}: not valid YAML: {yaml_error_text(error)}") from None
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: expected a YAML mapping, got {type(data).__name__}")
    return data
