"""The inverse's report: tables for scripts, the paper's Fig. 10, profile overlays, and the verdict in words.

``write_report(result, out)`` writes into ``out``:

- ``capsules.csv``, ``capsules.json``: one row per capsule, law and method (:class:`CapsuleFit` columns);
- ``population.json``: per law and method the shared G_s, scatter, drifts, verdict; the law comparison;
  the rows left out with their reasons; the charts used;
- ``fig10.png``: G_s against Λ, one series per law, with error bars (paper Fig. 10);
- ``overlays/<capsule>.png``: the recorded contour (when given) over each law's best-fit chart profile;
- ``report.txt`` and ``report.html``: the verdict, the charts, the table.

Every file is written atomically.
"""

from __future__ import annotations

import csv
import html
import io
import math
from pathlib import Path

import numpy as np

from capsulekit.charts.chart import area_centroid_z
from capsulekit.inverse.analysis import InverseResult
from capsulekit.inverse.fit import CapsuleFit
from capsulekit.output._atomic import json_ready, save_figure, write_json, write_text

COLORS = {"nh": "tab:blue", "sk": "tab:red"}


def capsule_rows(result: InverseResult) -> list[dict]:
    rows = [f.row() for f in result.fits]
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    return [{k: row.get(k, "") for k in columns} for row in rows]


def population_document(result: InverseResult) -> dict:
    return json_ready({
        "laws": result.laws, "charts": result.charts, "notes": result.notes,
        "populations": [p.as_dict() for p in result.populations],
        "comparison": result.comparison, "verdict": result.verdict(),
        "capsules": len(result.measurements), "source": result.measurements.source,
        "rejected": [{"row": r.row, "capsule": r.capsule, "column": r.column, "message": r.message}
                     for r in result.measurements.rejected]})


def write_report(result: InverseResult, out: str | Path, *, overlays: bool = True) -> Path:
    """Write every output of the module docstring into ``out`` (created); return it."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = capsule_rows(result)
    buffer = io.StringIO()
    if rows:
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    write_text(out / "capsules.csv", buffer.getvalue())
    write_json(out / "capsules.json", rows)
    write_json(out / "population.json", population_document(result))
    fig10(result, out / "fig10.png")
    if overlays:
        profile_overlays(result, out / "overlays")
    text = report_text(result)
    write_text(out / "report.txt", text)
    write_text(out / "report.html", report_html(result, text))
    return out


def fig10(result: InverseResult, path: Path) -> None:
    """G_s against Λ, one series per law (and method), with the 68 % intervals (paper Fig. 10)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, method in zip(axes, ("paper", "likelihood"), strict=True):
        for k, law in enumerate(result.laws):
            fits = [f for f in result.fits_of(law, method) if f.fitted]
            if not fits:
                continue
            lam = np.array([f.Lambda for f in fits])
            g = np.array([f.Gs_N_m for f in fits])
            err = np.array([[f.Gs_N_m - f.Gs_low_N_m for f in fits], [f.Gs_high_N_m - f.Gs_N_m for f in fits]])
            color = COLORS.get(law, f"C{k + 2}")
            ax.errorbar(lam, g, yerr=np.maximum(err, 0), fmt="o", color=color, capsize=2, label=law)
            pop = result.population(law, method)
            if math.isfinite(pop.Gs_N_m):
                ax.axhline(pop.Gs_N_m, color=color, lw=0.8, ls="--")
        ax.set_xlabel("Λ = P / (2π a)")
        ax.set_title(f"{method}")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:  # nothing fitted: no legend (and no matplotlib warning)
            ax.legend()
    axes[0].set_ylabel("G_s [N/m]")
    fig.suptitle("Shear modulus against mean elongation (paper Fig. 10)")
    fig.tight_layout()
    save_figure(fig, path)


def profile_overlays(result: InverseResult, folder: Path) -> None:
    """One figure per capsule: its recorded contour over each law's best-fit chart profile (likelihood)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    charts = result.used
    for capsule in result.measurements.capsules:
        fig, ax = plt.subplots(figsize=(5, 2.8))
        for k, law in enumerate(result.laws):
            fit = next((f for f in result.fits_of(law, "likelihood") if f.capsule == capsule.capsule), None)
            chart = charts.get(fit.chart) if fit is not None else None
            if fit is None or not fit.fitted or chart is None:
                continue
            zy = chart.profile(fit.size_ratio, fit.ca)
            loop = np.vstack([zy, zy[:1]])
            ax.plot(loop[:, 0], loop[:, 1], color=COLORS.get(law, f"C{k + 2}"), lw=1.2,
                    label=f"{law}: a/ℓ {fit.size_ratio:.3f}, Ca {fit.ca:.3g}")
        if capsule.contour is not None:
            c = capsule.contour.copy()
            c[:, 0] -= area_centroid_z(c)
            ax.plot(c[:, 0], c[:, 1], "k.", ms=2, label="recorded")
        for y in (-1, 1):
            ax.axhline(y, color="0.5", lw=2)
        ax.set_aspect("equal")
        ax.set_xlabel("z / ℓ")
        ax.set_ylabel("y / ℓ")
        ax.set_title(f"capsule {capsule.capsule}")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="lower left")
        fig.tight_layout()
        save_figure(fig, folder / f"{_safe(capsule.capsule)}.png")


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name)


def table_cells(f: CapsuleFit) -> list[str]:
    """One fit as the cells of :data:`HEADER` (the console and report tables)."""
    def g(x: float, spec: str = ".4g") -> str:
        return "–" if not math.isfinite(x) else format(x, spec)

    return [f.capsule, f.law, f.method, g(f.size_ratio, ".4f"), f"{g(f.ca, '.3g')} [{g(f.ca_low, '.3g')}, {g(f.ca_high, '.3g')}]",
            f"{g(f.Gs_N_m * 1e3, '.3g')} [{g(f.Gs_low_N_m * 1e3, '.3g')}, {g(f.Gs_high_N_m * 1e3, '.3g')}]",
            g(f.Lambda, ".3f"), f.status]


HEADER = ["capsule", "law", "method", "a/ℓ", "Ca [68 %]", "G_s mN/m [68 %]", "Λ", "status"]


def report_text(result: InverseResult) -> str:
    lines = ["capsulekit inverse analysis", "", "Verdict:", *("  " + v for v in result.verdict().splitlines()), "",
             "Charts:", *(f"  {k}: {v}" for k, v in result.charts.items())]
    if result.notes:
        lines += ["", "Notes:", *("  " + n for n in result.notes)]
    if result.measurements.rejected:
        lines += ["", "Rows left out:", *(f"  {r}" for r in result.measurements.rejected)]
    rows = [HEADER, *(table_cells(f) for f in result.fits)]
    widths = [max(len(r[k]) for r in rows) for k in range(len(HEADER))]
    lines += ["", "Capsules (paper: G_s mean ∓ std; likelihood: best fit and 68 % interval):"]
    lines += ["  " + "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    lines += ["", "Populations:"]
    for p in result.populations:
        lines.append(f"  {p.verdict}")
        lines += [f"    {t.words}" for t in p.trends[1:]]
    return "\n".join(lines) + "\n"


def report_html(result: InverseResult, text: str) -> str:
    rows = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in table_cells(f)) + "</tr>" for f in result.fits)
    head = "".join(f"<th>{html.escape(h)}</th>" for h in HEADER)
    verdict = "".join(f"<li>{html.escape(v)}</li>" for v in result.verdict().splitlines())
    return (f"<!doctype html><meta charset='utf-8'><title>capsulekit inverse</title>"
            f"<h1>Inverse analysis</h1><h2>Verdict</h2><ul>{verdict}</ul><img src='fig10.png' alt='Fig. 10'>"
            f"<h2>Capsules</h2><table border=1 cellpadding=3><tr>{head}</tr>{rows}</table>"
            f"<h2>Full report</h2><pre>{html.escape(text)}</pre>")
