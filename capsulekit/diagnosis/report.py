"""Writing a diagnosis into a folder (``capsulekit diagnose``); every file atomically.

- ``diagnosis.json``, for scripts: ``verdict`` (``consistent``, ``missing-physics``, ``unexplained``,
  ``not-identifiable``), ``words``, ``hypotheses`` ranked (each ``name``, ``group``, ``status``,
  ``score`` — its t —, ``p_value``, ``significant``, ``parameter``, ``value``, ``low``, ``high`` — the
  95 % interval —, the channels' estimates, ``edge`` — ``high``/``low`` when an alternative's best
  refit is at that end of the charts' range —, ``note``), ``Gs_before`` and ``Gs_after`` (the batch's shared
  G_s [N/m] with its 68 % interval and its drift with Λ), the regions before and after, and per capsule
  its fit and its offsets by region [µm];
- ``report.txt``: the verdict in words and the hypothesis table;
- ``residuals.png``: the batch's mean contour offset along the profile, before and after the named
  hypothesis is fitted out, its regions shaded, beside every capsule's contour coloured by its offset;
- ``gs_lambda.png``: G_s against Λ before and after the refit.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from capsulekit.diagnosis.analysis import Diagnosis
from capsulekit.diagnosis.residuals import REGIONS
from capsulekit.output._atomic import save_figure, write_json, write_text

HYPOTHESIS_KEYS = ("name", "group", "status", "t", "p_value", "significant", "parameter", "value", "low", "high",
                   "explained", "capsules", "contour_value", "contour_std", "population_value", "population_std",
                   "effect_um", "conditional_p", "edge", "note")
"""The keys of each entry of ``hypotheses`` in ``diagnosis.json`` (``t`` written as ``score``)."""


def _population(diagnosis: Diagnosis, which: str) -> dict | None:
    population = diagnosis.population(which)
    if population is None:
        return None
    drift = next((t for t in population.trends if t.against == "Λ"), None)
    return {"law": population.law, "value": population.Gs_N_m, "low": population.Gs_low_N_m,
            "high": population.Gs_high_N_m, "capsules": population.capsules, "p_shared": population.p_shared,
            "lambda_drift": None if drift is None else {"slope": drift.slope, "low": drift.low, "high": drift.high,
                                                        "drifts": drift.drifts, "words": drift.words}}


def document(diagnosis: Diagnosis) -> dict:
    """The content of ``diagnosis.json`` (module docstring)."""
    hypotheses = []
    for s in diagnosis.scores:
        entry = {k: getattr(s, k) for k in HYPOTHESIS_KEYS}
        entry["score"] = entry.pop("t")
        hypotheses.append(entry)
    fits = {f.capsule: f for f in diagnosis.before.fits}
    capsules = []
    for e in diagnosis.evidence:
        f = fits[e.capsule]
        capsules.append({"capsule": e.capsule, "size_ratio": f.size_ratio, "ca": f.ca, "Gs_N_m": f.Gs_N_m,
                         "Lambda": f.Lambda, "rms_um": e.contour.rms * e.point.ell_um,
                         "regions_um": {k: v * e.point.ell_um for k, v in e.contour.region_means().items()}})
    return {"verdict": diagnosis.verdict.code, "words": diagnosis.verdict.words,
            "named": diagnosis.verdict.hypothesis, "twin": diagnosis.verdict.twin, "law": diagnosis.law,
            "chart": diagnosis.chart, "refit_law": diagnosis.refit_law, "hypotheses": hypotheses,
            "Gs_before": _population(diagnosis, "before"), "Gs_after": _population(diagnosis, "after"),
            "regions_before": diagnosis.regions_before, "regions_after": diagnosis.regions_after,
            "capsules": capsules, "notes": diagnosis.notes}


def report_text(diagnosis: Diagnosis) -> str:
    """The verdict in words and the hypothesis table, as plain text."""
    lines = [f"Diagnosis of {len(diagnosis.evidence)} capsules against {diagnosis.law} ({diagnosis.chart})",
             "", f"Verdict: {diagnosis.verdict.code}", f"  {diagnosis.verdict.words}", ""]
    for label in ("before", "after"):
        g = _population(diagnosis, label)
        if g is not None:
            drift = g["lambda_drift"]["words"] if g["lambda_drift"] else ""
            lines.append(f"G_s {label} ({g['law']}): {g['value']:.4g} N/m ({g['low']:.4g}–{g['high']:.4g}); {drift}")
    lines += ["", f"{'hypothesis':16s} {'group':10s} {'status':16s} {'t':>7s} {'p':>9s}  value [95 %]"]
    for s in diagnosis.scores:
        value = f"{s.value:.3g} [{s.low:.3g}, {s.high:.3g}] {s.parameter}" if s.status == "tested" else ""
        lines.append(f"{s.name:16s} {s.group:10s} {s.status:16s} {s.t:7.2f} {s.p_value:9.2g}  "
                     f"{'*' if s.significant else ' '} {value} {s.note}".rstrip())
    lines += ["", "Mean contour offset by region [µm] (before → after):"]
    after = {t.region: t for t in diagnosis.regions_after}
    for t in diagnosis.regions_before:
        a = after.get(t.region)
        lines.append(f"  {t.region:12s} {t.mean:+.3f} (t {t.t:+.1f}) → "
                     + (f"{a.mean:+.3f} (t {a.t:+.1f})" if a else "–"))
    lines += [f"note: {n}" for n in diagnosis.notes]
    return "\n".join(lines) + "\n"


def residual_figure(diagnosis: Diagnosis, path: Path) -> None:
    """``residuals.png`` (module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (line, shapes) = plt.subplots(1, 2, figsize=(11, 4.2))
    if diagnosis.evidence:
        ell = np.array([e.point.ell_um for e in diagnosis.evidence])[:, None]
        before = np.stack([e.contour.offsets for e in diagnosis.evidence]) * ell
        after = diagnosis.offsets_after()
        fraction = np.arange(before.shape[1]) / before.shape[1]
        regions = diagnosis.evidence[0].contour.regions
        colours = plt.cm.Pastel1(np.arange(len(REGIONS)))
        for k in range(len(fraction)):
            line.axvspan(fraction[k] - 0.5 / len(fraction), fraction[k] + 0.5 / len(fraction), color=colours[regions[k]],
                         lw=0)
        for values, label in ((before, "base model"), (after, f"with {diagnosis.verdict.hypothesis}")):
            if values is None:
                continue
            mean = values.mean(axis=0)
            se = values.std(axis=0, ddof=1) / np.sqrt(len(values)) if len(values) > 1 else np.zeros_like(mean)
            line.plot(fraction, mean, label=label)
            line.fill_between(fraction, mean - se, mean + se, alpha=0.3)
        line.axhline(0.0, color="k", lw=0.5)
        line.set(xlabel="arc length from the front tip / perimeter (regions of the first capsule shaded)",
                 ylabel="mean offset, recorded − simulated [µm]")
        line.legend(handles=[*line.get_legend_handles_labels()[0],
                             *[plt.Rectangle((0, 0), 1, 1, color=colours[k]) for k in range(len(REGIONS))]],
                    labels=[*line.get_legend_handles_labels()[1], *REGIONS], fontsize=7)
        limit = max(float(np.abs(before).max()), 1e-6)
        for e, offsets in zip(diagnosis.evidence, before, strict=True):
            points = e.contour.reference * e.point.ell_um
            drawn = shapes.scatter(points[:, 0], points[:, 1], c=offsets, cmap="coolwarm", vmin=-limit, vmax=limit, s=4)
        fig.colorbar(drawn, ax=shapes, label="offset [µm] (recorded outside: red)")
        shapes.set(aspect="equal", xlabel="z [µm]", ylabel="y [µm]", title="every capsule's fitted profile")
    fig.suptitle(textwrap.fill(diagnosis.verdict.words, 160), fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def gs_figure(diagnosis: Diagnosis, path: Path) -> None:
    """``gs_lambda.png`` (module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for result, label, marker in ((diagnosis.before, f"{diagnosis.law} (base)", "o"),
                                  (diagnosis.after, _refit_label(diagnosis), "s")):
        if result is None:
            continue
        fits = [f for f in result.fits if f.fitted and f.method == "likelihood"]
        lam = np.array([f.Lambda for f in fits])
        g = np.array([f.Gs_N_m for f in fits])
        err = np.array([[f.Gs_N_m - f.Gs_low_N_m for f in fits], [f.Gs_high_N_m - f.Gs_N_m for f in fits]])
        ax.errorbar(lam, g, yerr=err, fmt=marker, ms=4, capsize=2, label=label)
    ax.set(xlabel="Λ = P / (2π a)", ylabel="G_s [N/m]", yscale="log")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def _refit_label(diagnosis: Diagnosis) -> str:
    named = diagnosis.named
    what = f", {named.name} {named.value:.3g}" if named is not None and named.name != "law-family" else ""
    return f"{diagnosis.refit_law} (refit{what})"


def write_diagnosis(diagnosis: Diagnosis, out: str | Path) -> Path:
    """Every file of the module docstring into ``out`` (created); return it."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "diagnosis.json", document(diagnosis))
    write_text(out / "report.txt", report_text(diagnosis))
    residual_figure(diagnosis, out / "residuals.png")
    gs_figure(diagnosis, out / "gs_lambda.png")
    return out
