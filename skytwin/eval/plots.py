"""Plots of scored trajectories (matplotlib Agg), after the paper's Fig. 13–15.

- `error_over_time.png`: every method's position error norm [m] over time, fault windows shaded;
- `NAME_sigma.png`: per axis (E, N, U) the error [m] against the estimate's ±1σ and ±3σ envelope: the error its
  covariance describes, in ENU, or for a VIO in its gauge (anchored at its first pose), as its NEES is scored.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skytwin.eval.evaluate import MethodResult
from skytwin.eval.figure_png import save_figure


def _shade(ax, windows) -> None:
    for k, (start, end) in enumerate(windows):
        ax.axvspan(start, end, color="tab:red", alpha=0.12, label="GPS fault window" if k == 0 else None)


def plot_results(results: list[MethodResult], windows: list[tuple[float, float]], out_dir: str | Path) -> list[Path]:
    """Write the plots into out_dir (created); return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    fig, ax = plt.subplots(figsize=(10, 4))
    _shade(ax, windows)
    for r in results:
        label = f"{r.name} ({'SE(3)-aligned' if r.aligned else 'ENU'})"
        ax.plot(r.t, np.linalg.norm(r.error, axis=1), lw=1.0, label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position error [m]")
    ax.set_title("Position error over time")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    written.append(save_figure(fig, out / "error_over_time.png", dpi=110))
    for r in results:
        in_gauge = r.aligned and r.covariance_error is not None
        error = r.covariance_error if r.covariance_error is not None else r.error
        fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
        for axis, (ax, label) in enumerate(zip(axes, ("east", "north", "up"), strict=True)):
            _shade(ax, windows)
            ax.plot(r.t, error[:, axis], color="k", lw=0.9, label="error" + (" (its gauge)" if in_gauge else ""))
            if r.sigma is not None:
                s = r.sigma[:, axis]
                ax.fill_between(r.t, -3 * s, 3 * s, color="tab:blue", alpha=0.12, label="±3σ")
                ax.fill_between(r.t, -s, s, color="tab:blue", alpha=0.3, label="±1σ")
            finite = np.abs(error[:, axis])
            if r.sigma is not None:
                finite = np.concatenate([finite, 3 * r.sigma[:, axis][np.isfinite(r.sigma[:, axis])]])
            if len(finite):  # the first seconds before alignment can carry huge σ: don't let them set the scale
                limit = 1.1 * max(float(np.percentile(finite, 98)), float(np.abs(error[:, axis]).max()), 1e-3)
                ax.set_ylim(-limit, limit)
            ax.set_ylabel(f"{label} [m]")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="upper left", fontsize=8)
        axes[0].set_title(f"{r.name}: error against its covariance")
        axes[-1].set_xlabel("t [s]")
        fig.tight_layout()
        written.append(save_figure(fig, out / f"{r.name}_sigma.png", dpi=110))
    return written
