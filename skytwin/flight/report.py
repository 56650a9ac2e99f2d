"""The `skytwin run` report: `report.md` (figures beside it in `figures/`) and a self-contained `report.html`
(the same figures inlined as base64 PNG), after the paper's figures.

- `top_view.png`: every method's trajectory and the truth over a top view of the playground (`skytwin.scene`
  layout: buildings, stands, track, pitch, trees);
- `fig13_ate.png`: the combinations' ATE (the paper's Fig. 13);
- `error_over_time.png`, `NAME_sigma.png`: error and covariance over time (Fig. 14/15, `skytwin.eval.plots`);
- `fig16_faults.png`: east error of the multimodal methods through the GPS fault windows (Fig. 16);
- `flight_loop.png`: the closed loop: error of the estimate the controller flew on;
- `wind.png`: the wind estimate's east and north components with ±2σ against the truth
  (`truth/wind.csv`), the scored windows shaded;
- `frames.png`: sample RGB and depth frames from the recorded dataset.
"""

from __future__ import annotations

import base64
import html
import logging
import re
from pathlib import Path

import numpy as np

from skytwin.core.methods import METHODS, method
from skytwin.eval.coverage import partial_methods
from skytwin.eval.evaluate import MethodResult

log = logging.getLogger(__name__)
COLORS = {m.name: m.color for m in METHODS.values()}


def _multimodal(name: str) -> bool:
    """Whether the method fuses vision and GPS (the paper's multimodal combinations)."""
    m = method(name)
    return m is not None and "cam0" in m.inputs and "gps0" in m.inputs


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    from skytwin.eval.figure_png import save_figure

    fig.tight_layout()
    return save_figure(fig, path, dpi=100)


def _windows(metrics: dict) -> list[tuple[float, float]]:
    return [(float(f[0]), float(f[1])) for f in metrics["scenario"].get("faults", [])]


def _shade(ax, windows) -> None:
    for k, (a, b) in enumerate(windows):
        ax.axvspan(a, b, color="tab:red", alpha=0.12, label="GPS fault window" if k == 0 else None)


def top_view(path: Path, layout, truth_xy: np.ndarray, trajectories: dict[str, np.ndarray]) -> Path:
    """Trajectories (name → N×2 ENU xy) over the playground's layout, zoomed on the flight."""
    from matplotlib.patches import Circle, Rectangle
    from matplotlib.transforms import Affine2D

    from skytwin.scene.layout import track_centerline

    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 6.5))
    ax.set_facecolor("#e8efe0")
    L, W = layout.pitch_size_m
    ax.add_patch(Rectangle((-L / 2, -W / 2), L, W, facecolor="#b9d9a5", edgecolor="white", lw=1.5, zorder=0))
    ax.plot([0, 0], [-W / 2, W / 2], color="white", lw=1.0, zorder=0.5)
    ax.add_patch(Circle((0, 0), 9.15, fill=False, edgecolor="white", lw=1.0, zorder=0.5))
    for lane in (0, layout.lane_count):
        c = track_centerline(layout, lane) if lane else None
        if c is not None:
            ax.plot(c[:, 0], c[:, 1], color="#c9765b", lw=1.0, zorder=1)
    inner = track_centerline(layout, 1)
    ax.plot(inner[:, 0], inner[:, 1], color="#c9765b", lw=1.0, zorder=1)
    for box in layout.boxes:
        (x, y, _), (sx, sy, _) = box.center, box.size
        color = {"building": "#8a8a8a", "stand": "#a89f91"}.get(box.kind, "#6b6b6b")
        patch = Rectangle((x - sx / 2, y - sy / 2), sx, sy, color=color, zorder=2)
        patch.set_transform(Affine2D().rotate_around(x, y, box.yaw_rad) + ax.transData)
        ax.add_patch(patch)
    for tree in layout.trees:
        ax.add_patch(Circle((tree.x, tree.y), tree.crown_radius_m, color="#4f7f3a", alpha=0.7, zorder=2))
    ax.plot(truth_xy[:, 0], truth_xy[:, 1], color="k", lw=2.0, label="truth", zorder=4)
    for name, xy in trajectories.items():
        ax.plot(xy[:, 0], xy[:, 1], lw=1.0, color=COLORS.get(name), label=name, zorder=5)
    span = np.vstack([truth_xy] + list(trajectories.values()))
    lo, hi = np.percentile(span, 1, axis=0), np.percentile(span, 99, axis=0)
    pad = max(10.0, 0.15 * float(np.max(hi - lo)))
    lo = np.minimum(lo - pad, [-L / 2 - 5, -W / 2 - 5])  # always show the whole pitch for context
    hi = np.maximum(hi + pad, [L / 2 + 5, W / 2 + 5])
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_title("Trajectories over the playground (top view, ENU)")
    ax.legend(loc="upper right", fontsize=8)
    return _save(fig, path)


def fig13(path: Path, metrics: dict) -> Path:
    plt = _plt()
    names = list(metrics["methods"])
    ate = [metrics["methods"][n]["ate_m"] or np.nan for n in names]
    aligned = [metrics["methods"][n]["ate_aligned_m"] or np.nan for n in names]
    fig, ax = plt.subplots(figsize=(8, 4))
    x = np.arange(len(names))
    ax.bar(x - 0.2, ate, 0.4, label="ATE (ENU; SE(3)-aligned for vo_imu)",
           color=[COLORS.get(n, "gray") for n in names])
    ax.bar(x + 0.2, aligned, 0.4, label="ATE SE(3)-aligned", color="lightgray", edgecolor="k")
    for xi, v in zip(x, ate, strict=True):
        if np.isfinite(v):
            ax.text(xi - 0.2, v, f"{v:.2f}", ha="center", va="bottom", fontsize=8)
    ax.set_xticks(x, names, rotation=15)
    ax.set_ylabel("RMSE [m]")
    ax.set_title("Position error of the combinations (cf. the paper's Fig. 13)")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def fig16(path: Path, results: list[MethodResult], windows) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 4))
    _shade(ax, windows)
    for r in results:
        if _multimodal(r.name):
            ax.plot(r.t, r.error[:, 0], lw=1.0, color=COLORS.get(r.name), label=r.name)
    return _finish(fig, ax, path, "east (x) error [m]",
                   "GPS faults on the east axis: with and without fault handling and the twin (cf. Fig. 16)")


def flight_loop(path: Path, flight, windows) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 3.5))
    _shade(ax, windows)
    for positions, style, label in (
            (flight.measurement, dict(lw=0.8, color="gray"), "online multi-sensor estimate into the twin EKF"),
            (flight.twin_prediction, dict(lw=0.6, color="tab:green", alpha=0.7), "twin prediction (over the link)"),
            (flight.setpoint_prediction, dict(lw=0.6, color="tab:orange", alpha=0.7), "setpoint baseline"),
            (flight.control, dict(lw=1.2, color="tab:red"), "twin EKF output = what the controller flew on")):
        ax.plot(flight.t, np.linalg.norm(positions - flight.truth, axis=1), label=label, **style)
    return _finish(fig, ax, path, "position error [m]", "The closed loop during the flight")


def wind_figure(path: Path, estimate, truth, scored: list[tuple[float, float]]) -> Path:
    """East and north wind [m/s]: the estimate with its ±2σ band, the truth (None: not in the dataset) and
    the spans the score covers (`scored`: (start, end) [s], shaded)."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
    for k, (ax, name) in enumerate(zip(axes, ("east", "north"), strict=True)):
        sd = np.sqrt(estimate.variance[:, k])
        ax.fill_between(estimate.t, estimate.wind_world[:, k] - 2 * sd, estimate.wind_world[:, k] + 2 * sd,
                        color="tab:blue", alpha=0.2, lw=0, label="estimate ±2σ")
        ax.plot(estimate.t, estimate.wind_world[:, k], color="tab:blue", lw=1.0, label="estimate (wind.csv)")
        if truth is not None:
            ax.plot(truth.t, truth.wind_world[:, k], color="k", lw=0.6, alpha=0.8, label="truth (truth/wind.csv)")
        for i, (a, b) in enumerate(scored):
            ax.axvspan(a, b, color="tab:green", alpha=0.07, lw=0, label="scored windows" if i == 0 else None)
        shown = estimate.wind_world[estimate.t >= estimate.t[0] + 2.0, k]  # past the filter's wide first prior
        shown = np.concatenate([shown, truth.wind_world[:, k]]) if truth is not None else shown
        if shown.size:
            lo, hi = float(np.min(shown)), float(np.max(shown))
            ax.set_ylim(lo - 1.5, hi + 1.5)
        ax.set_ylabel(f"wind {name} [m/s]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[0].set_title("Wind from the twin's drag model (ENU, towards which the air moves)")
    axes[1].set_xlabel("t [s]")
    return _save(fig, path)


def wind_text(metrics: dict, has_truth: bool) -> str:
    """The wind section's text, with metrics.json `wind`."""
    from skytwin.eval.wind import AFTER_S, WINDOW_S

    w = metrics.get("wind") or {}
    text = ("The wind filter (`trajectories/wind.csv`) sets the twin's nominal body-drag model against the "
            "accelerometer's body-frame specific force, at the twin EKF's velocity and attitude. ")
    if not has_truth:
        return text + "This dataset has no `truth/wind.csv`, so the estimate is not scored."
    rmse = w.get("rmse_h_10s_m_s")
    score = "n/a (the flight is too short)" if rmse is None else f"{rmse:.3f} m/s"
    return text + (f"Horizontal RMSE of the {WINDOW_S:g}-s window means after {AFTER_S:g} s: {score} over "
                   f"{w.get('n_windows', 0)} window(s), those flown throughout (shaded in the figure).")


def _finish(fig, ax, path: Path, ylabel: str, title: str) -> Path:
    """Time axis, labels, grid and legend of a time-series figure, then save it."""
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def frames_sheet(path: Path, dataset: Path, n: int = 3, frames: list | None = None) -> Path | None:
    """`n` evenly spaced RGB | depth pairs (`skytwin.eval.contact_sheet`): `frames` kept in memory during the
    flight, else read from the dataset's cam0/depth0."""
    import cv2

    from skytwin.eval.contact_sheet import contact_sheet

    frames = frames if frames else _dataset_frames(dataset, n)
    if not frames:
        return None
    captions = [f"t = {f.t:.1f} s" for f in frames]
    sheet = contact_sheet(frames, captions, scale=0.5)
    cv2.imwrite(str(path), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    return path


def _dataset_frames(dataset: Path, n: int) -> list:
    import cv2

    from skytwin.core.measurements import RgbdFrame
    from skytwin.flight.sinks import sample_indices
    from skytwin.io.euroc import EurocReader

    reader = EurocReader(dataset)
    index = reader.frame_index("cam0") if reader.has("cam0") else []
    frames = []
    for k in sample_indices(len(index), n):
        ns, name = index[k]
        bgr = cv2.imread(str(reader.root / "cam0" / "data" / name), cv2.IMREAD_COLOR)
        depth = cv2.imread(str(reader.root / "depth0" / "data" / name), cv2.IMREAD_UNCHANGED)
        if bgr is None or depth is None:
            continue
        frames.append(RgbdFrame((ns - reader.t0_ns) / 1e9, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), depth,
                                reader.intrinsics("cam0"), reader.depth_scale))
    return frames


def _fmt(v) -> str:
    return f"{v:.3f}" if isinstance(v, int | float) and not isinstance(v, bool) else ("–" if v is None else str(v))


def metrics_table(metrics: dict) -> str:
    rows = ["| method | ATE [m] | ATE aligned [m] | RPE 1 m | RPE 10 m | NEES (3 dof) | fault max [m] | "
            "fault RMSE [m] | outside faults RMSE [m] | camera-fault max [m] | camera-fault RMSE [m] |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    partial = set(partial_methods(metrics["methods"]))
    for name, m in metrics["methods"].items():
        fw = m.get("fault_windows") or {}
        cw = m.get("camera_fault_windows") or {}
        label = (f"{name} (PARTIAL: {m['trajectory_coverage']:.0%} of its poses, {m['truth_coverage']:.0%} of the "
                 "truth)") if name in partial else name
        if m.get("failed"):  # a pose graph that failed in flight: scored on its estimates up to then
            label = f"{label} (FAILED in flight at {str(m['failed']).split(':')[0]})"
        rows.append(f"| {label} | {_fmt(m['ate_m'])} | {_fmt(m['ate_aligned_m'])} | {_fmt(m['rpe_1m'])} | "
                    f"{_fmt(m['rpe_10m'])} | {_fmt(m['nees_mean'])} | {_fmt(fw.get('max_m'))} | "
                    f"{_fmt(fw.get('rmse_m'))} | {_fmt(m['outside_faults_rmse_m'])} | {_fmt(cw.get('max_m'))} | "
                    f"{_fmt(cw.get('rmse_m'))} |")
    return "\n".join(rows)


def prediction_section(metrics: dict) -> list[str]:
    """The predictors' displacement scores (metrics.json `prediction`), one row per horizon."""
    pred = metrics.get("prediction")
    if not pred:
        return []
    names = ("twin", "setpoint", "constant_velocity")
    md = ["## Predictions, scored on displacement", "",
          "RMS of the 3-D error [m] of each predictor's displacement p(t+h) − p(t) against the true one, from "
          "what was known at t (t ≥ 5 s, every 1 s): the nominal twin run forward from the EKF output at t "
          "through the mission's setpoints; the setpoint change; the EKF velocity × h. The ratio columns are "
          "the twin's error over each baseline's (the target is ≤ 0.5 at 1 s and 3 s).", "",
          "| h [s] | " + " | ".join(names) + " | twin / setpoint | twin / constant velocity |",
          "|---|---|---|---|---|---|"]
    for h, row in pred.items():
        ratios = [row["twin"] / row[b] if row.get("twin") is not None and row.get(b) else None
                  for b in ("setpoint", "constant_velocity")]
        md.append(f"| {h} | " + " | ".join(_fmt(row.get(n)) for n in names) + " | "
                  + " | ".join(_fmt(r) for r in ratios) + " |")
    return md + [""]


def calibration_section(metrics: dict) -> list[str]:
    """The VIO's camera–IMU calibration against the rig's truth (metrics.json `vio_calibration`): what the
    written calibration the VIO started from was off by, and where its online estimate ended."""
    cal = metrics.get("vio_calibration")
    if not cal or not cal.get("errors"):
        return []
    errors, estimated = cal["errors"], cal["estimated"]
    states = [name.replace("_", " ") for name, on in estimated.items() if on]
    md = ["## VIO calibration", "",
          "Errors against the rig's true calibration (truth/calibration.yaml, which the VIO never reads) of the "
          "written one in cam0/sensor.yaml, the VIO's prior, and of the VIO's online estimate ± its 1σ. "
          + (f"Estimated online: {', '.join(states)} (every solve in trajectories/vo_imu.calibration.csv)."
             if states else "Online estimation is off (the scenario's `vio: {calibration: {time_offset: true, "
             "extrinsic_rotation: true}}` switches it on): the VIO flew on the written calibration."), "",
          "| | time offset error [ms] | mount rotation error [deg] |", "|---|---|---|",
          f"| written (prior) | {errors['prior']['time_offset_ms']:.2f} | {errors['prior']['rotation_deg']:.3f} |"]
    for label, title in (("at_30s", "estimate, 30 s in"), ("final", "estimate, end")):
        e = errors.get(label)
        if e:
            md.append(f"| {title} (t = {e['t_s']:.0f} s) | {e['time_offset_ms']:.2f} ± {e['time_offset_sigma_ms']:.2f}"
                      f" | {e['rotation_deg']:.3f} ± {e['rotation_sigma_deg']:.3f} |")
    return md + [""]


def lifecycle_section(out: Path, metrics: dict) -> list[str]:
    """The twin EKF's fault lifecycle: its figures from metrics.json and every transition, with its reason,
    from the decisions file (a user reads here when the filter stopped and started trusting the GPS)."""
    md: list[str] = []
    for name, m in metrics["methods"].items():
        life = m.get("lifecycle")
        path = out / "trajectories" / f"{name}.decisions.csv"
        if not life or not path.is_file():
            continue
        after = ", ".join("never" if a is None else f"{a:.1f} s" for a in life["accepted_after_s"]) or "–"
        md += [f"## Fault lifecycle: {name}", "",
               f"{life['alarms']} drift alarm(s); longest hold {life['hold_s_max']:.1f} s; "
               f"{life['hold_fraction']:.0%} of the steps in a hold; position measurements used again after each "
               f"fault window's end: {after}. RMSE 30–60 s after the windows: "
               + (f"{m['after_faults_rmse_m']:.3f} m." if m.get("after_faults_rmse_m") is not None else
                  "n/a (the flight ends before)."),
               "", "Every transition, with what the filter did with that step's position measurement (`used`, "
               "`gated`, `fault_hold`, `recovered`, `position_reset`, `drift_alarm`; `no_fix`: no new GPS fix came "
               "that step, as when the twin re-synchronises between fixes):",
               "", "| t [s] | decision | why |", "|---|---|---|"]
        for line in path.read_text().splitlines()[1:]:
            cells = line.split(",")
            if len(cells) > 9 and cells[9]:
                md.append(f"| {int(cells[0]) * 1e-9:.1f} | {cells[1]} | {cells[9]} |")
        md.append("")
    return md


def _wind_section(out: Path, dataset: Path, metrics: dict, figs: Path) -> tuple[str, str, Path | None]:
    from skytwin.flight.run import wind_scored_spans
    from skytwin.io.truth import TruthReader
    from skytwin.io.wind_csv import read_wind_csv

    estimate = read_wind_csv(out / "trajectories" / "wind.csv")
    truth = TruthReader(dataset).wind()
    if not len(estimate.t):
        return "Wind from the twin", wind_text(metrics, truth is not None), None
    scored = wind_scored_spans(estimate.t, estimate.wind_world, dataset)
    figure = wind_figure(figs / "wind.png", estimate, truth, scored)
    return "Wind from the twin", wind_text(metrics, truth is not None), figure


def write_report(out: Path, scenario, metrics: dict, results: list[MethodResult], flight, settings: dict,
                 note: str) -> tuple[Path, Path]:
    """Write figures, `report.md` and `report.html` into `out`."""
    from skytwin.eval.plots import plot_results
    from skytwin.io.trajectory import read_tum
    from skytwin.scene.layout import generate_layout

    figs = out / "figures"
    figs.mkdir(exist_ok=True)
    windows = _windows(metrics)
    trajectories = {r.name: read_tum(out / "trajectories" / f"{r.name}.txt").position_world[:, :2]
                    for r in results}
    truth = read_tum(out / "trajectories" / "groundtruth.txt").position_world[:, :2]
    layout = generate_layout(scenario.scene.seed)
    sections: list[tuple[str, str, Path | None]] = [
        ("Trajectories over the playground", "Causal estimates of every method and the body's true path "
         "(vo_imu is drawn in the ENU frame fixed by its first GPS fixes; it is scored SE(3)-aligned).",
         top_view(figs / "top_view.png", layout, truth, trajectories)),
        ("Fig. 13: the combinations", "ATE RMSE of each method.", fig13(figs / "fig13_ate.png", metrics)),
    ]
    plots = plot_results(results, windows, figs)
    sections.append(("Fig. 14: error over time", "Position error norm of every method; fault windows shaded.",
                     plots[0]))
    for p in plots[1:]:
        sections.append((f"Fig. 15: {p.stem.removesuffix('_sigma')} error and covariance",
                         "Per-axis error against the method's own ±1σ / ±3σ.", p))
    sections.append(("Fig. 16: fault comparison", "East error of the multimodal methods through the GPS faults.",
                     fig16(figs / "fig16_faults.png", results, windows)))
    sections.append(("The closed loop", note, flight_loop(figs / "flight_loop.png", flight, windows)))
    sections.append(_wind_section(out, flight.dataset, metrics, figs))
    sheet = frames_sheet(figs / "frames.png", flight.dataset, frames=flight.sample_frames)
    sections.append(("Sample RGB and depth frames", "From `dataset/mav0/cam0` and `depth0`.", sheet))

    md = [f"# skytwin run: scenario `{scenario.name}`, seed {scenario.seed}, {scenario.duration_s:g} s", "",
          f"> **How this flight was closed.** {note}", "", "## Metrics", "", metrics_table(metrics), "",
          "ATE is evo's APE translation RMSE, unaligned in ENU for methods using GPS, SE(3)-aligned for vo_imu. "
          "NEES is the mean position NEES (3 dof: 3 = consistent, larger = over-confident), in each method's "
          "own frame (vo_imu: its gauge, anchored at its first pose, its covariance the VIO's marginals plus the "
          "drift its calibration prior allows); the naive graph is over-confident by "
          "design (white GPS noise, no fault handling). Fault columns are "
          "inside the scenario's GPS fault windows that fall in the flight (– if none). The estimators read only "
          "sensor streams (live in the loop; the same streams are in `dataset/mav0/`), never truth; truth is "
          "read here, to score.", ""]
    md += prediction_section(metrics)
    md += lifecycle_section(out, metrics)
    md += calibration_section(metrics)
    for title, text, img in sections:
        md += [f"## {title}", "", text, ""]
        if img is not None:
            md += [f"![{title}](figures/{img.name})", ""]
    md += ["## Settings", "", "| setting | value |", "|---|---|"]
    md += [f"| {k} | {str(v).replace('|', '/')} |" for k, v in settings.items()]
    md += ["", "## Outputs", "", "- `metrics.json` (the schema of skytwin's docs/DESIGN.md), "
           "`trajectories/NAME.txt` + `NAME.cov.csv`, `trajectories/wind.csv` (the wind estimate, ENU, with "
           "its variance), `trajectories/groundtruth.txt` (body, ENU, TUM), "
           "`dataset/` (EuRoC + TUM).", ""]
    md_path = out / "report.md"
    md_path.write_text("\n".join(md))
    html_path = out / "report.html"
    html_path.write_text(markdown_to_html("\n".join(md), figs))
    return md_path, html_path


def markdown_to_html(md: str, figs: Path) -> str:
    """A small converter for the report's own markdown (headings, tables, quotes, lists, images inlined)."""
    body, table = [], []

    def inline(text: str) -> str:
        text = html.escape(text, quote=False)
        text = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", text)
        return re.sub(r"`(.+?)`", r"<code>\1</code>", text)

    def flush_table() -> None:
        if table:
            rows = [r for r in table if not set(r.replace("|", "").strip()) <= {"-", " "}]
            cells = [[c.strip() for c in r.strip().strip("|").split("|")] for r in rows]
            out = ["<table>"] + ["<tr>" + "".join(f"<th>{c}</th>" for c in cells[0]) + "</tr>"]
            out += ["<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in cells[1:]]
            body.append("\n".join(out) + "</table>")
            table.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        flush_table()
        image = re.match(r"!\[(.*)\]\(figures/(.+)\)", line)
        if image:
            data = base64.b64encode((figs / image.group(2)).read_bytes()).decode("ascii")
            body.append(f'<img alt="{html.escape(image.group(1))}" src="data:image/png;base64,{data}">')
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{inline(line[level:].strip())}</h{level}>")
        elif line.startswith("> "):
            body.append(f"<blockquote>{inline(line[2:])}</blockquote>")
        elif line.startswith("- "):
            body.append(f"<ul><li>{inline(line[2:])}</li></ul>")
        elif line.strip():
            body.append(f"<p>{inline(line)}</p>")
    flush_table()
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}"
             "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}"
             "img{max-width:100%}blockquote{background:#fff4d6;border-left:4px solid #e0a800;padding:.5em 1em}")
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>skytwin run report</title>"
            f"<style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")
