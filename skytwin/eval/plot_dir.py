"""The `eval --plot` folder, made (and its marker written) before any score is written.

A folder that cannot be made (a path through a file, no permission) is then a one-line EvalError,
not a traceback after metrics.json already exists.
"""

from __future__ import annotations

from pathlib import Path

from skytwin.core.errors import EvalError
from skytwin.io.marker import write_marker


def prepare_plot_dir(folder: str | Path) -> Path:
    """Create `folder` (parents too) if needed, marking a new one as skytwin's; EvalError if impossible."""
    folder = Path(folder)
    existed = folder.is_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise EvalError(f"--plot {folder}: cannot create the folder ({error.strerror or error})") from None
    if not existed:
        write_marker(folder, "eval-plots")
    return folder
