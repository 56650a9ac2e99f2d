"""The `eval --plot` folder, made (and its marker written) before any score is written.

A folder that cannot be made (a path through a file, no permission) is then a one-line EvalError,
not a traceback after metrics.json already exists.
"""

from __future__ import annotations

from pathlib import Path

from skytwin.core.errors import DatasetError, EvalError
from skytwin.io.marker import make_output_dir


def prepare_plot_dir(folder: str | Path) -> Path:
    """Create `folder` (parents too) if needed, marking a new one as skytwin's; EvalError if impossible."""
    try:
        return make_output_dir(folder, "eval-plots")
    except DatasetError as error:
        raise EvalError(f"--plot {error}") from None
