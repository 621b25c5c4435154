"""Model and refit: the batch analysed again with a hypothesis's parameter at its shared value.

A refit changes either what the model is — the law and the chart parameters the inverse holds
(:func:`capsulekit.inverse.infer`'s ``laws`` and ``physics``) — or what was recorded, corrected for an
instrument effect. A corrected contour's profile observables (L, L_p, a_app, P) are measured on it again. Each returns
``(capsules, law, physics)`` for :func:`~capsulekit.inverse.infer`:

- ``prestress``, ``bending``, ``off-centre``: the chart of the family at the value (``physics``; the
  depth offset √ of ``off-centre``'s (x/ℓ)²);
- ``area-dilatation``: Evans–Skalak at K_s/G_s = 3 + Δ (the ES chart family), in place of the base law;
- ``law-family``: the other family's law (NH ↔ SK C = 1);
- ``aspect-ratio``: the square channel declared taken for a rectangular one of the same width W (what
  the image shows between the walls) and depth W/(W/h): ℓ = √(W h)/2 shrinks by √(W/h), so every
  length over ℓ (contour, L, L_p, a_app, P and their errors) grows by it; v_o/V stays (V = Q/(W h) is
  whatever the flow rate gives);
- ``edge-offset``: every contour moved inward by δ along its normal;
- ``pixel-size``: every contour and v_o divided by 1 + ε;
- ``blur``: every contour moved outward by σ²κ/2 (the first-order inverse of the blur's shift).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from capsulekit.charts.cases import resample_closed
from capsulekit.diagnosis.residuals import curvature, outward_normals
from capsulekit.inverse.likelihood import CONTOUR_POINTS, PROFILE_SCALARS
from capsulekit.inverse.measurements import Capsule
from capsulekit.recordings.profile import contour_measures

REFIT_POINTS = CONTOUR_POINTS
"""Points a corrected contour is resampled to: what the contour fit reads (its curvature, for ``blur``,
is then taken over ~2 µm steps of a 20 µm capsule, not over the recorded contour's noise)."""


def _with_contour(capsule: Capsule, contour) -> Capsule:
    """``capsule`` with a corrected contour (over ℓ) and the profile observables measured on it."""
    measured = contour_measures(contour, 1.0)
    observed = dict(capsule.observed)
    for name in PROFILE_SCALARS:
        if name in observed and np.isfinite(measured[name]):
            observed[name] = measured[name]
    return replace(capsule, contour=contour, observed=observed)


def _moved(capsule: Capsule, offset) -> Capsule:
    """``capsule`` with its contour moved along its outward normal by ``offset(contour)`` (over ℓ)."""
    if capsule.contour is None:
        return capsule
    contour = resample_closed(capsule.contour, REFIT_POINTS)
    return _with_contour(capsule, contour + offset(contour)[:, None] * outward_normals(contour))


def edge_offset(capsules: list[Capsule], law: str, delta_um: float) -> tuple[list[Capsule], str, dict]:
    return [_moved(c, lambda p, c=c: np.full(len(p), -delta_um / c.ell_um)) for c in capsules], law, {}


def blur(capsules: list[Capsule], law: str, variance_um2: float) -> tuple[list[Capsule], str, dict]:
    return [_moved(c, lambda p, c=c: 0.5 * variance_um2 / c.ell_um**2 * curvature(p)) for c in capsules], law, {}


def pixel_size(capsules: list[Capsule], law: str, error: float) -> tuple[list[Capsule], str, dict]:
    scale = 1.0 + error
    out = []
    for c in capsules:
        observed = dict(c.observed)
        if "vo_over_V" in observed:
            observed["vo_over_V"] /= scale
        moved = replace(c, observed=observed, vo_m_s=c.vo_m_s / scale)
        out.append(moved if c.contour is None else _with_contour(moved, c.contour / scale))
    return out, law, {}


def family_parameter(name: str, member_value=float):
    """The refit of a family hypothesis: the family's chart at ``member_value(value)`` of ``name``."""
    def refit(capsules: list[Capsule], law: str, value: float) -> tuple[list[Capsule], str, dict]:
        return capsules, law, {name: member_value(value)}

    return refit


def area_dilatation(base_ratio: float):
    """The refit of ``area-dilatation`` whose Δ is counted from K_s/G_s = ``base_ratio``."""
    def refit(capsules: list[Capsule], law: str, change: float) -> tuple[list[Capsule], str, dict]:
        return capsules, f"es:dilatation_ratio={base_ratio + change:g}", {}

    return refit


def aspect_ratio(capsules: list[Capsule], law: str, width_over_depth: float) -> tuple[list[Capsule], str, dict]:
    """The refit of ``aspect-ratio``: each capsule in a W × h channel of W/h ``width_over_depth``, W the
    separation of the walls in its recording where they are in view (:attr:`Capsule.walls_um`: the
    width on the capsule's own scale, right whatever the pixel size and whatever side was declared —
    the width, or √(Wh) as the paper did), else the declared width; ℓ = √(Wh)/2."""
    out = []
    for c in capsules:
        walls = math.isfinite(c.walls_um)
        width = c.walls_um if walls else c.width_um if math.isfinite(c.width_um) else 2.0 * c.ell_um
        depth = width / width_over_depth
        ell = math.sqrt(width * depth) / 2.0
        scale = c.ell_um / ell
        observed = {k: v * (1.0 if k == "vo_over_V" else scale) for k, v in c.observed.items()}
        error = {k: v * (1.0 if k == "vo_over_V" else scale) for k, v in c.error.items()}
        note = (f"refitted as a rectangular channel {width:.4g} × {depth:.4g} µm (W/h {width_over_depth:.4g}"
                + (", W the walls' separation in the image)" if walls else ")"))
        out.append(replace(c, channel="rectangular", ell_um=ell, width_um=width, depth_um=depth, observed=observed,
                           error=error, contour=None if c.contour is None else c.contour * scale,
                           notes=(*c.notes, note)))
    return out, law, {}


def law_family(others: dict[str, tuple[str, dict[str, float]]]):
    """The refit of ``law-family``: the law ``others`` names for the base law, with its parameters."""
    def refit(capsules: list[Capsule], law: str, fraction: float) -> tuple[list[Capsule], str, dict]:
        other, parameters = others[law.split(":")[0]]
        return capsules, other + (":" + ",".join(f"{k}={v:g}" for k, v in parameters.items()) if parameters else ""), {}

    return refit
