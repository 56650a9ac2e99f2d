"""Figures are written palettised: fewer bytes, the same picture, the same bytes every time."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

from skytwin.eval.figure_png import figure_png, save_figure


def _line_plot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.linspace(0.0, 400.0, 8000)
    fig, ax = plt.subplots(figsize=(10, 4))
    ax.fill_between(t, -1 - 0.01 * t, 1 + 0.01 * t, color="tab:blue", alpha=0.3)
    ax.plot(t, np.sin(t / 7.0) + 0.1 * np.sin(3.1 * t), color="k", lw=0.9)
    ax.axvspan(50, 150, color="tab:red", alpha=0.12)
    return fig


def test_a_figure_is_palettised_smaller_and_looks_the_same():
    fig = _line_plot()
    rgba = io.BytesIO()
    fig.savefig(rgba, format="png", dpi=110)
    small = figure_png(fig, dpi=110)
    assert len(small) < 0.6 * len(rgba.getvalue())
    with Image.open(io.BytesIO(small)) as palettised, Image.open(rgba) as full:
        assert palettised.mode == "P" and palettised.size == full.size
        difference = np.abs(np.asarray(palettised.convert("RGB"), float) - np.asarray(full.convert("RGB"), float))
    assert difference.mean() < 1.0 and np.percentile(difference, 99.9) < 24.0


def test_the_same_figure_gives_the_same_bytes(tmp_path):
    first = save_figure(_line_plot(), tmp_path / "a.png", dpi=100)
    second = save_figure(_line_plot(), tmp_path / "b.png", dpi=100)
    assert first.read_bytes() == second.read_bytes()
