"""Matplotlib figures as small PNGs: a 256-colour palette instead of 8-bit RGBA.

A line plot has a few dozen distinct colours plus their anti-aliasing ramps, so an adaptive palette (median cut,
no dithering) looks the same and takes about a third of the bytes. It matters because every run writes a dozen
figures twice, as files and inlined in report.html, and a 400-s study cell has a disk budget. Photographs (the
sample frames) do not go through here.
"""

from __future__ import annotations

import io
from pathlib import Path

from skytwin.io.atomic import write_bytes_atomic


def figure_png(fig, dpi: int, **savefig_kwargs) -> bytes:
    """The figure rendered at `dpi`, palettised to ≤ 256 colours, as PNG bytes (deterministic for a figure)."""
    from PIL import Image

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, **savefig_kwargs)
    buffer.seek(0)
    with Image.open(buffer) as image:
        palette = image.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    out = io.BytesIO()
    palette.save(out, format="PNG", optimize=True)
    return out.getvalue()


def save_figure(fig, path: str | Path, dpi: int) -> Path:
    """Write `figure_png(fig, dpi)` to `path` atomically and close the figure."""
    import matplotlib.pyplot as plt

    write_bytes_atomic(path, figure_png(fig, dpi))
    plt.close(fig)
    return Path(path)
