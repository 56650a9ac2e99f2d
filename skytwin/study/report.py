"""study.json, study.md and a self-contained study.html (figures inlined as base64 PNG, matplotlib Agg):
ATE per method with 95 % CI error bars (Fig. 13 style), position error over time per method (median and
10–90 % band across seeds, Fig. 16 style), the aggregates, the paired comparisons and the failed cells."""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path
from typing import Any

from skytwin.core.errors import StudyError
from skytwin.io.atomic import write_text_atomic
from skytwin.study.aggregate import FinishedCell
from skytwin.study.series import Band, error_bands

TABLE_METRICS = ("ate_m", "rpe_10m", "nees_mean", "fault_windows.max_m", "outside_faults_rmse_m",
                 "after_faults_rmse_m", "lifecycle.hold_s_max", "lifecycle.accepted_after_max_s")


def json_safe(value: Any) -> Any:
    """NaN and ±inf → None (null), recursively: study.json is strict JSON."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value


def _num(value: Any, digits: int = 3) -> str:
    return "n/a" if value is None or (isinstance(value, float) and not math.isfinite(value)) else f"{value:.{digits}f}"


def _ci(ci: list) -> str:
    return f"[{_num(ci[0])}, {_num(ci[1])}]"


def _figure_png(fig) -> str:
    import matplotlib.pyplot as plt

    from skytwin.eval.figure_png import figure_png

    data = figure_png(fig, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return base64.b64encode(data).decode("ascii")


def ate_bar_chart(aggregates: dict) -> str | None:
    """Base64 PNG: mean ATE per method and scenario with 95 % CI error bars (Fig. 13 style)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    labels = sorted(aggregates)
    methods = sorted({m for label in labels for m in aggregates[label]})
    if not methods:
        return None
    fig, ax = plt.subplots(figsize=(max(6.0, 1.2 * len(methods) * len(labels)), 4.0))
    width = 0.8 / len(labels)
    x = np.arange(len(methods))
    for k, label in enumerate(labels):
        means, lo, hi = [], [], []
        for method in methods:
            s = aggregates[label].get(method, {}).get("ate_m", {})
            mean = s.get("mean")
            mean = mean if mean is not None and math.isfinite(mean) else np.nan
            ci = [c if c is not None and math.isfinite(c) else np.nan for c in s.get("ci95", [None, None])]
            means.append(mean)
            lo.append(mean - ci[0] if math.isfinite(ci[0]) else 0.0)
            hi.append(ci[1] - mean if math.isfinite(ci[1]) else 0.0)
        ax.bar(x + (k - (len(labels) - 1) / 2) * width, means, width, yerr=[lo, hi], capsize=3, label=label)
    ax.set_xticks(x, methods, rotation=20, ha="right")
    ax.set_ylabel("ATE [m] (mean, 95 % CI)")
    # `ate_m` as `skytwin eval` scores it: in ENU, unaligned; a method whose frame is not ENU (the VIO) aligned
    ax.set_title("ATE per method across seeds (ENU, unaligned; SE(3)-aligned for a method not in ENU, e.g. a VIO)",
                 fontsize=10)
    ax.legend(title="scenario")
    ax.grid(axis="y", alpha=0.3)
    return _figure_png(fig)


def error_band_figure(label: str, bands: dict[str, Band], faults: list[tuple[float, float]] = ()) -> str | None:
    """Base64 PNG: position error over time per method, median line and 10–90 % band (Fig. 16 style), with
    the GPS fault windows [s] shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not bands:
        return None
    fig, ax = plt.subplots(figsize=(9.0, 4.0))
    t_max = max(float(band.t[-1]) for band in bands.values())
    shown = [(start, min(end, t_max)) for start, end in faults if start < t_max]
    for k, (start, end) in enumerate(shown):
        ax.axvspan(start, end, color="0.85", lw=0, label="GPS fault" if k == 0 else None)
    for method, band in bands.items():
        (line,) = ax.plot(band.t, band.median, lw=1.2, label=f"{method} (n={band.n})")
        ax.fill_between(band.t, band.p10, band.p90, color=line.get_color(), alpha=0.2, lw=0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("position error [m]")
    ax.set_ylim(bottom=0.0)
    ax.set_xlim(0.0, t_max)
    ax.set_title(f"{label}: position error, median and 10–90 % across seeds")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _figure_png(fig)


def markdown(document: dict) -> str:
    """study.md: the spec line, the seed label, the aggregates, the paired comparisons, the cells."""
    spec = document["spec"]
    lines = [f"# Study `{spec['name']}`", ""]
    if spec.get("description"):
        lines += [spec["description"], ""]
    seeds = document["seeds"]
    lines += [f"- spec: `{document['spec_source']}`", f"- commit: `{document['commit']}`",
              f"- seeds: {seeds[0]}–{seeds[-1]} ({len(seeds)})" if seeds else "- seeds: none",
              f"- tuning seeds: {'**yes: not a report result**' if document['tuning_seeds'] else 'no'}"]
    commits = sorted({c.get("commit") or "unknown" for c in document["cells"] if c["status"] == "finished"})
    if commits and commits != [document["commit"]]:
        lines.append(f"- cells ran at commits: {', '.join(f'`{c[:12]}`' for c in commits)}")
    lines.append("")
    cells = document["cells"]
    finished = [c for c in cells if c["status"] == "finished"]
    lines += [f"{len(finished)} of {len(cells)} cells finished.", "",
              "`nees_mean` is the mean position NEES (3 dof: 3 = consistent, larger = over-confident) in each "
              "method's own frame; the naive graph is over-confident by design (white GPS noise, no fault "
              "handling).", ""]
    for label, methods in document["aggregates"].items():
        # a metric no method has on this scenario (after-fault spans on a flight too short for them) is left out
        columns = [m for m in TABLE_METRICS if any(metrics[m]["n"] for metrics in methods.values())]
        lines += [f"## {label}", "", "mean [95 % CI] (median; worst seed) over the finished seeds", "",
                  "| method | n | " + " | ".join(columns) + " |", "|---|---|" + "---|" * len(columns)]
        for method, metrics in methods.items():
            row = [method, str(metrics["ate_m"]["n"])]
            for metric in columns:
                s = metrics[metric]
                worst = s["worst"]
                row.append(f"{_num(s['mean'])} {_ci(s['ci95'])} ({_num(s['median'])}; "
                           f"{worst['seed'] if worst['seed'] is not None else '-'}: {_num(worst['value'])})"
                           if s["n"] else "n/a")
            lines.append("| " + " | ".join(row) + " |")
        lines.append("")
        for pair, metrics in document["paired"].get(label, {}).items():
            lines += [f"Paired `{pair}` (median ratio [bootstrap 95 % CI], Wilcoxon p):", "",
                      "| metric | n | median ratio | 95 % CI | Wilcoxon p |", "|---|---|---|---|---|"]
            for metric, p in metrics.items():
                if p["n"]:
                    lines.append(f"| {metric} | {p['n']} | {_num(p['median_ratio'])} | {_ci(p['ci95'])} | "
                                 f"{_num(p['wilcoxon_p'])} |")
            unpaired = [metric for metric, p in metrics.items() if not p["n"]]
            if unpaired:  # a metric one of the two lacks (the lifecycle), or a span these flights do not reach
                lines += ["", f"Not paired on these flights: {', '.join(unpaired)}."]
            lines.append("")
    failed = [c for c in cells if c["status"] != "finished"]
    lines += ["## Failed cells", ""]
    if failed:
        lines += ["| scenario | seed | status | attempts | why |", "|---|---|---|---|---|"]
        for c in failed:
            why = (c["error"] or "").replace("|", "\\|")
            lines.append(f"| {c['scenario']} | {c['seed']} | {c['status']} | {c['attempts']} | {why} |")
    else:
        lines.append("None.")
    lines += ["", "## Cells", "", "| scenario | seed | status | wall [s] | path |", "|---|---|---|---|---|"]
    for c in cells:
        lines.append(f"| {c['scenario']} | {c['seed']} | {c['status']} | {_num(c['wall_s'], 1)} | "
                     f"{c['path'] or '-'} |")
    return "\n".join(lines) + "\n"


def _md_tables_to_html(text: str) -> str:
    """Just enough Markdown for study.md (headings, lists, pipe tables, paragraphs) as escaped HTML."""
    out, table = [], []

    def flush() -> None:
        if table:
            rows = [r for r in table if not set(r.replace("|", "").strip()) <= {"-"}]
            cells = [[html.escape(c.strip().replace("\\|", "|")) for c in r.strip().strip("|").split(" | ")]
                     for r in rows]
            out.append("<table><tr>" + "".join(f"<th>{c}</th>" for c in cells[0]) + "</tr>"
                       + "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in cells[1:])
                       + "</table>")
            table.clear()

    for line in text.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        flush()
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            out.append(f"<h{level}>{html.escape(line[level:].strip())}</h{level}>")
        elif line.startswith("- "):
            out.append(f"<li>{html.escape(line[2:])}</li>")
        elif line.strip():
            out.append(f"<p>{html.escape(line)}</p>")
    flush()
    return "\n".join(out)


def html_page(document: dict, md_text: str, figures: list[tuple[str, str]]) -> str:
    body = _md_tables_to_html(md_text)
    figs = "".join(f'<figure><img alt="{html.escape(title)}" src="data:image/png;base64,{png}">'
                   f"<figcaption>{html.escape(title)}</figcaption></figure>" for title, png in figures)
    style = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
             "table{border-collapse:collapse;margin:1em 0;font-size:0.85em}"
             "td,th{border:1px solid #ccc;padding:2px 6px;text-align:left}img{max-width:100%}")
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>study {html.escape(document['spec']['name'])}"
            f"</title><style>{style}</style></head><body>{figs}{body}</body></html>\n")


def fault_windows(cell: FinishedCell) -> list[tuple[float, float]]:
    """The GPS fault windows [s] of a cell's scenario (metrics.json's scenario.faults; the same every seed)."""
    try:
        faults = json.loads((cell.run / "metrics.json").read_text(encoding="utf-8"))["scenario"]["faults"]
        return [(float(f[0]), float(f[1])) for f in faults]
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return []


def write_outputs(out: Path, document: dict, cells: list[FinishedCell], force: bool = False) -> None:
    """study.json, study.md and study.html in `out`, each written atomically (an existing one is replaced
    only with `force`: the runner rewrites its own)."""
    for name in ("study.json", "study.md", "study.html"):
        if (out / name).exists() and not force:
            raise StudyError(f"{out / name}: exists; not overwriting it without --force")
    safe = json_safe(document)
    write_text_atomic(out / "study.json", json.dumps(safe, indent=1, allow_nan=False) + "\n", StudyError)
    md_text = markdown(safe)
    write_text_atomic(out / "study.md", md_text, StudyError)
    figures: list[tuple[str, str]] = []
    bar = ate_bar_chart(safe["aggregates"])
    if bar:
        figures.append(("ATE per method (mean, 95 % CI)", bar))
    for label in sorted({c.label for c in cells}):
        mine = sorted((c for c in cells if c.label == label), key=lambda c: c.seed)
        png = error_band_figure(label, error_bands(mine), fault_windows(mine[0]))
        if png:
            figures.append((f"{label}: position error over time (median, 10–90 %)", png))
    write_text_atomic(out / "study.html", html_page(safe, md_text, figures), StudyError)
