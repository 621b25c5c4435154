"""The mismatch diagnosis (capsulekit.diagnosis) on batches made from the shipped tube charts: the
contour offsets and regions against closed forms, and end to end a null batch, a batch of SK capsules
analysed as NH, and an edge offset (an inverse crime: the recordings are chart profiles with correlated
edge noise; the blind study with finer simulations and rendered recordings is docs/mismatch.md's)."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

import capsulekit as ck
from capsulekit.charts import OutsideChartError, find_chart, shipped_charts
from capsulekit.cli import app
from capsulekit.diagnosis import diagnose, hypotheses
from capsulekit.diagnosis.hypotheses import Point, Setting, outline
from capsulekit.diagnosis.residuals import (
    REGIONS,
    curvature,
    normal_offsets,
    outward_normals,
    profile_regions,
    stations,
)
from capsulekit.inverse.measurements import Capsule, Measurements
from capsulekit.observables import meridian_outline, mid_plane_profile
from capsulekit.recordings.profile import contour_measures

ELL_UM = 20.0
GS_N_M = 1e-4
MU_PA_S = 1e-3


def circle(radius, count=400, centre=(0.0, 0.0)):
    t = np.linspace(0, 2 * np.pi, count, endpoint=False)
    return np.column_stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)])


def test_offsets_of_concentric_circles_are_the_radius_difference_signed_outward_and_curvature_is_one_over_r():
    reference = stations(circle(1.0))
    assert np.allclose(normal_offsets(circle(1.1), reference), 0.1, atol=1e-4)
    assert np.allclose(normal_offsets(circle(0.9), reference), -0.1, atol=1e-4)
    # second differences over the station spacing h err by (hκ)²/4 = 0.24 % here
    assert np.allclose(curvature(stations(circle(2.0, 1024), 64)), 0.5, rtol=3e-3)
    normals = outward_normals(reference)
    assert np.allclose(np.einsum("kd,kd->k", normals, reference), 1.0, atol=1e-3)


@pytest.fixture(scope="module")
def tube():
    charts = shipped_charts()
    return charts, find_chart(charts, law="nh", geometry="circular"), find_chart(charts, law="sk", geometry="circular")


def test_regions_follow_the_normal_and_a_dimple_exists_only_behind_a_parachute(tube):
    _, nh, _ = tube
    convex = profile_regions(stations(nh.profile(1.1, 0.01)))
    parachute_profile = stations(nh.profile(0.9, 0.1))
    parachute = profile_regions(parachute_profile)
    assert nh.interpolate("Lp", 0.9, 0.1) > 0.1 and nh.interpolate("Lp", 1.1, 0.01) == pytest.approx(0, abs=1e-3)
    assert 4 not in convex and np.count_nonzero(parachute == 4) >= 2
    assert parachute[0] == 0 and set(range(4)) <= set(parachute)  # station 0 is the front tip
    # the front tip is the most downstream region, the dimple lies nearer the axis than the rim
    z = parachute_profile[:, 0]
    assert z[parachute == 0].min() > z[parachute == 2].max()
    assert np.abs(parachute_profile[parachute == 4, 1]).max() < np.abs(parachute_profile[parachute == 3, 1]).max()
    assert REGIONS[4] == "rear dimple"


def test_the_outline_hides_the_dimple_and_equals_a_convex_profile(tube):
    _, nh, _ = tube
    convex = stations(nh.profile(1.1, 0.01))
    assert np.abs(normal_offsets(meridian_outline(convex, 512), convex)).max() < 2e-3
    parachute = stations(nh.profile(0.9, 0.1))
    offsets = normal_offsets(meridian_outline(parachute, 512), parachute)
    regions = profile_regions(parachute)
    depth = nh.interpolate("Lp", 0.9, 0.1)
    assert offsets[regions == 4].max() == pytest.approx(depth, rel=0.15)  # the dimple's depth, seen flat
    assert np.abs(offsets[regions < 3]).max() < 2e-3


def test_in_the_square_channel_the_outline_is_the_charts_interpolated_mesh_projected_and_hides_the_dimple():
    square = find_chart(shipped_charts(), law="nh", geometry="square", prestress=0.0)
    i, j = np.argwhere(square.steady)[len(np.argwhere(square.steady)) // 2]
    assert np.array_equal(square.shape(square.size_ratios[i], square.capillary_numbers[j]), square.values("shape")[i, j])
    mesh = ck.icosphere(4).with_points(square.shape(0.925, 0.05))  # between nodes: the two interpolants agree
    assert np.abs(normal_offsets(stations(mid_plane_profile(mesh)), stations(square.profile(0.925, 0.05)))).max() < 1e-3
    setting = Setting(square, ())
    assert hypotheses()["focus"].missing(setting) is None
    assert "no 3D steady shapes" in hypotheses()["focus"].missing(
        Setting(replace(square, data={k: v for k, v in square.data.items() if k != "shape"})))
    point = Point(0.9, 0.1, ELL_UM)
    parachute = setting.base(point).profile
    offsets, regions = normal_offsets(outline(setting, point), parachute), profile_regions(parachute)
    assert offsets[regions == 4].max() == pytest.approx(square.interpolate("Lp", 0.9, 0.1), rel=0.15)
    assert np.abs(offsets[regions < 2]).max() < 2e-3  # front tip and shoulders: the outline is the mid-plane


def test_the_blur_signature_of_a_sphere_is_minus_sigma_squared_over_twice_the_radius(tube):
    charts, nh, _ = tube
    setting = Setting(nh, tuple(charts))
    point = Point(0.9, 0.005, ELL_UM)
    base = setting.base(point)
    blurred = hypotheses()["blur"].predict(setting, point, 1.0)
    radius_um = ELL_UM * np.mean(np.linalg.norm(base.profile, axis=1))
    shift = normal_offsets(blurred.profile, base.profile) * ELL_UM
    assert np.median(shift) == pytest.approx(-0.5 / radius_um, rel=0.1)


def correlated(rng, count, sigma_um, correlation=0.8):
    """AR(1) edge noise along a contour [ℓ]: neighbouring points correlated 0.8 (about 5 points)."""
    e = np.empty(count)
    e[0] = rng.normal()
    for k in range(1, count):
        e[k] = correlation * e[k - 1] + math.sqrt(1 - correlation**2) * rng.normal()
    return e * sigma_um / ELL_UM


def batch(chart, seed, *, edge_um=0.0, count=20, noise_um=0.3, focus=0.0):
    """``count`` capsules of one G_s (V = G_s Ca / μ) at random (a/ℓ, Ca) inside ``chart``, their contours
    the chart's profiles moved ``focus`` of the way to the capsule's outline (the focus hypothesis's
    forward model) and outward by ``edge_um``, with correlated edge noise; no flow rate."""
    rng = np.random.default_rng(seed)
    setting = Setting(chart, ())
    capsules = []
    while len(capsules) < count:
        a = rng.uniform(0.88, 1.15)
        low, high = chart.ca_bounds(a)
        ca = math.exp(rng.uniform(math.log(max(low, 0.01)), math.log(0.9 * high)))
        p = stations(chart.profile(a, ca), 128)
        if focus:
            p = stations(p + focus * normal_offsets(outline(setting, Point(a, ca, ELL_UM)), p)[:, None]
                         * outward_normals(p), 128)
        p = p + (edge_um / ELL_UM + correlated(rng, len(p), noise_um))[:, None] * outward_normals(p)
        measured = contour_measures(p, 1.0)  # as capsulekit measure does, over ℓ
        observed = {"L": measured["L"], "Lp": max(measured["Lp"], 0.0), "a_app": measured["a_app"]}
        error = {"L": 0.02 * observed["L"], "Lp": 0.02, "a_app": 0.01 * observed["a_app"]}
        vo = chart.interpolate("vo_over_V", a, ca) * GS_N_M * ca / MU_PA_S
        capsules.append(Capsule(f"c{len(capsules)}", len(capsules) + 1, chart.geometry, ELL_UM, math.nan, math.nan,
                                observed, error, vo, MU_PA_S, math.nan, {"vo": 0.01, "mu": 0.02, "V": 0.0}, contour=p))
    return Measurements(capsules)


def test_the_aspect_ratio_refit_keeps_the_width_declared_or_seen_by_the_walls_and_every_recorded_length(tube):
    """``aspect-ratio`` at W/h = 1.21: the square channel declared 42 µm wide becomes 42 × 34.7 µm, ℓ shrinks
    by √1.21 = 1.1, and each length over ℓ grows by it, so that none changes in µm; v_o/V stays."""
    from capsulekit.diagnosis.refit import aspect_ratio

    t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    contour = np.column_stack([1.1 * np.cos(t), np.sin(t)])
    square = Capsule("c", 1, "square", 21.0, 42.0, 42.0, {"L": 2.2, "Lp": 0.1, "a_app": 1.0, "vo_over_V": 1.2},
                     {"L": 0.04, "Lp": 0.02, "a_app": 0.01, "vo_over_V": 0.01}, 1e-3, 0.05, math.nan, {}, contour=contour)
    (moved,), law, physics = aspect_ratio([square], "nh", 1.21)
    assert law == "nh" and physics == {}
    assert moved.channel == "rectangular" and moved.width_um == 42.0 and moved.depth_um == pytest.approx(42 / 1.21)
    assert moved.ell_um == pytest.approx(math.sqrt(moved.width_um * moved.depth_um) / 2) == pytest.approx(21 / 1.1)
    for name in ("L", "Lp", "a_app"):
        assert moved.observed[name] * moved.ell_um == pytest.approx(square.observed[name] * square.ell_um)
        assert moved.error[name] * moved.ell_um == pytest.approx(square.error[name] * square.ell_um)
    assert moved.observed["vo_over_V"] == 1.2 and moved.vo_m_s == square.vo_m_s
    np.testing.assert_allclose(moved.contour * moved.ell_um, contour * square.ell_um)
    # the walls in the recording 5 % farther apart than declared (a square of side √(Wh) declared, as the
    # paper did): they are the width, on the capsule's own scale; at W/h (1.05)² ℓ is the declared one
    walled = replace(square, walls_um=42.0 * 1.05)
    (seen,), _, _ = aspect_ratio([walled], "nh", 1.05**2)
    assert seen.width_um == pytest.approx(44.1) and seen.depth_um == pytest.approx(40.0)
    assert seen.ell_um == pytest.approx(21.0) and seen.observed["L"] == pytest.approx(2.2)
    assert "the walls' separation" in seen.notes[-1]
    charts, nh, _ = tube
    assert "declared square" in hypotheses()["aspect-ratio"].missing(Setting(nh, tuple(charts)))
    squares = [c for c in shipped_charts() if c.geometry == "square"]
    without = Setting(squares[0], tuple(squares))
    assert "--geometry rectangular" in hypotheses()["aspect-ratio"].missing(without)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_null_batch_is_consistent_and_sk_capsules_analysed_as_nh_name_the_law_family(tube):
    charts, nh, sk = tube
    null = diagnose(batch(nh, 0), "nh", charts=charts)
    assert null.verdict.code == "consistent", null.verdict.words
    assert not any(s.significant for s in null.scores)
    assert {s.name: s.status for s in null.scores}["viscosity"] == "not identifiable"
    assert {s.name: s.status for s in null.scores}["prestress"] == "tested"  # the shipped tube family α 0, 0.02, 0.05
    assert {s.name: s.status for s in null.scores}["bending"] == "untested"  # no bending family shipped
    wrong = diagnose(batch(sk, 2), "nh", charts=charts)
    assert wrong.verdict.code == "missing-physics" and wrong.verdict.hypothesis == "law-family", wrong.verdict.words
    before, after = wrong.population("before"), wrong.population("after")
    assert wrong.refit_law.startswith("sk")
    assert before.Gs_N_m > 2 * GS_N_M and after.Gs_N_m == pytest.approx(GS_N_M, rel=0.05)
    assert next(t for t in before.trends if t.against == "Λ").drifts
    assert not next(t for t in after.trends if t.against == "Λ").drifts


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_an_edge_offset_is_found_and_told_apart_from_a_pixel_size_error_only_when_that_is_ruled_out(tube):
    charts, nh, _ = tube
    shifted = batch(nh, 1, edge_um=0.6)
    twins = diagnose(shifted, "nh", charts=charts)
    assert twins.verdict.code == "not-identifiable"
    assert {twins.verdict.hypothesis, twins.verdict.twin} == {"edge-offset", "pixel-size"}
    optics = {k: v for k, v in hypotheses().items() if k != "pixel-size"}
    named = diagnose(shifted, "nh", charts=charts, candidates=optics)
    assert named.verdict.code == "missing-physics" and named.verdict.hypothesis == "edge-offset", named.verdict.words
    edge = named.scores[0]
    # refined by refits (measured 0.627 [0.453, 0.800]; the linear estimate 0.566 [0.44, 0.69])
    assert edge.low < 0.6 < edge.high and edge.high - edge.low < 0.4
    assert named.population("after").Gs_N_m == pytest.approx(GS_N_M, rel=0.05)
    assert abs(math.log(named.population("after").Gs_N_m / GS_N_M)) < abs(math.log(named.population("before").Gs_N_m / GS_N_M))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_concealed_prestress_is_named_with_its_value_and_the_refit_corrects_gs(tube):
    """Capsules of the shipped α = 0.02 tube chart analysed with the stress-free base model (the walls
    pinning the pixel size): G_s is 24 % high before, within 5 % after. The capsules are the chart's own
    profiles, so its resolution error is left out (``resolution=False``, the inverse's setting for
    identical twins): carried, its 0.035ℓ on L (its largest sample, next to Ca_max) doubles the contour
    σ of every refit and the interval with it (0.0174 [−0.014, 0.049])."""
    charts, _, _ = tube
    inflated = find_chart(charts, law="nh", geometry="circular", prestress=0.02)
    result = diagnose(batch(inflated, 3), "nh", charts=charts, measured={"pixel-size": (0.0, 0.003)}, resolution=False)
    assert result.verdict.code == "missing-physics" and result.verdict.hypothesis == "prestress", result.verdict.words
    # the profile likelihood's interval over the refits, in units of the batch's overdispersion (measured
    # 0.0187 [−0.0008, 0.0381] with every refit under the base chart's error; 0.0212 [0.0088, 0.0336]
    # when each refit had its blend's smaller own error; the linear estimate 0.0183 [0.0096, 0.027])
    assert result.named.low < 0.02 < result.named.high and result.named.high - result.named.low < 0.04
    assert "refined by" in result.named.note
    assert result.population("before").Gs_N_m > 1.15 * GS_N_M
    assert result.population("after").Gs_N_m == pytest.approx(GS_N_M, rel=0.05)
    assert not any(t.significant for t in result.regions_after)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_concealed_area_dilatation_is_named_by_its_refits_and_the_refit_corrects_gs(tube):
    """Capsules of the shipped Evans–Skalak K_s/G_s = 10 tube chart analysed as NH (walls pinning the
    pixel size): G_s is twice the truth and drifts with Λ; the refits over Δ(K_s/G_s) 0–17 (the shipped
    ES family 3, 10, 20) fit best near 7, inside the scan, and better than the edge offset the contours
    alone point to."""
    charts, _, _ = tube
    stiff = next(c for c in charts if c.law == "es" and c.attrs["law_parameters"]["dilatation_ratio"] == 10)
    result = diagnose(batch(stiff, 3), "nh", charts=charts, measured={"pixel-size": (0.0, 0.003)})
    assert result.verdict.code == "missing-physics" and result.verdict.hypothesis == "area-dilatation", result.verdict.words
    assert result.named.low <= 7 <= result.named.high and result.named.edge == ""  # measured 6 [4, 9]
    assert result.population("before").Gs_N_m > 1.8 * GS_N_M
    assert result.population("after").Gs_N_m == pytest.approx(GS_N_M, rel=0.06)  # measured +4.5 %
    assert {s.name: s.significant for s in result.scores}["edge-offset"]  # significant alone, beaten by the refit
    assert result.scores[0].name == "area-dilatation"  # ranked first in the report and diagnosis.json


def declared_square(measurements, width_over_depth):
    """The capsules of a W × h channel (ℓ = √(Wh)/2 = ``ELL_UM``) as recorded by someone who takes it for a
    square channel of the width W its walls show: ℓ = W/2, every length over ℓ smaller by √(W/h)."""
    scale = 1 / math.sqrt(width_over_depth)
    ell = ELL_UM / scale
    return Measurements([replace(c, channel="square", ell_um=ell, width_um=2 * ell, depth_um=2 * ell,
                                 observed={k: v * scale for k, v in c.observed.items()},
                                 error={k: v * scale for k, v in c.error.items()}, contour=c.contour * scale)
                         for c in measurements.capsules])


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_capsules_of_the_papers_channel_declared_square_name_the_aspect_ratio_and_its_refit_corrects_gs():
    """Capsules of the shipped 57.5 × 52 NH chart declared square (as wide as their walls, the walls
    pinning the pixel size): G_s is over-estimated (docs/physics-effects.md: 8–27 % over the domain) and
    the refits over W/h, chosen over every square-channel hypothesis, find W/h and correct G_s."""
    charts = shipped_charts()
    rect = find_chart(charts, law="nh", geometry="rectangular", width_over_depth=1.10577)
    ratio = float(rect.attrs["width_over_depth"])
    result = diagnose(declared_square(batch(rect, 5), ratio), "nh", charts=charts,
                      measured={"pixel-size": (0.0, 0.003)})
    assert result.verdict.code == "missing-physics" and result.verdict.hypothesis == "aspect-ratio", result.verdict.words
    named = result.named  # scanned over W/h 1–1.2 (the shipped square, 57.5 × 52 and W/h 1.2 charts)
    assert named.low <= ratio <= named.high and named.edge == "" and result.refit_law == "nh"
    assert result.population("before").Gs_N_m > 1.1 * GS_N_M
    assert result.population("after").Gs_N_m == pytest.approx(GS_N_M, rel=0.05)  # measured +17.7 % → −0.4 %
    assert next(iter(result.after.used.values())).geometry == "rectangular"


def test_a_best_refit_at_the_end_of_its_scan_reads_as_a_bound_in_the_verdict():
    """An alternative's best refit at the end of the charts' range: the value may lie beyond, so the
    verdict says ≥ (or ≤) and the interval runs past the charts (not 'interval 7 to 7')."""
    from capsulekit.diagnosis.ranking import HypothesisScore, decide

    cases = (("high", 7.0, 5.0, 7.0, "Δ(K_s/G_s) ≥ 7, the end of the charts' range; 95 % interval from 5 to beyond it"),
             ("low", 0.0, 0.0, 2.0, "Δ(K_s/G_s) ≤ 0, the end of the charts' range; 95 % interval from below it to 2"))
    for edge, value, low, high, words in cases:
        score = HypothesisScore("area-dilatation", "membrane", "Δ(K_s/G_s)", "tested", value=value, low=low, high=high,
                                p_value=1e-3, significant=True, edge=edge)
        verdict, _, _ = decide([], [score], {}, hypotheses())
        assert verdict.code == "missing-physics" and words in verdict.words, verdict.words


def write_batch(measurements, folder):
    """A batch as ``capsulekit measure`` writes one: measurements.csv, contours/ (µm) and summary.json."""
    rows = []
    (folder / "contours").mkdir(parents=True)
    for c in measurements.capsules:
        rows.append({"capsule": c.capsule, "channel": "circular", "ell_um": c.ell_um, "L_um": c.observed["L"] * c.ell_um,
                     "Lp_um": c.observed["Lp"] * c.ell_um, "a_app_um": c.observed["a_app"] * c.ell_um,
                     "vo_mm_s": c.vo_m_s * 1e3, "mu_Pa_s": c.mu_Pa_s})
        np.savetxt(folder / "contours" / f"{c.capsule}.csv", c.contour * c.ell_um, delimiter=",", header="z_um,y_um",
                   comments="")
    keys = list(rows[0])
    (folder / "measurements.csv").write_text("\n".join([",".join(keys)] + [",".join(str(r[k]) for k in keys)
                                                                          for r in rows]) + "\n")
    (folder / "summary.json").write_text(json.dumps({"walls": {"found": True, "separation_um": 2 * ELL_UM,
                                                               "channel_width_um": 2 * ELL_UM},
                                                     "metadata": {"pixel_size_um": 0.425}}))


def test_a_measured_folder_gives_each_capsule_the_walls_separation_and_the_pixel_size_they_measure(tube, tmp_path):
    from capsulekit.diagnosis.inputs import read_batch

    _, nh, _ = tube
    write_batch(batch(nh, 1), tmp_path / "measured")
    table, known, notes = read_batch(tmp_path / "measured")
    assert {c.walls_um for c in table.capsules} == {2 * ELL_UM}  # aspect-ratio's width, on the capsules' scale
    assert known["pixel-size"][0] == 0.0 and "walls in view" in notes[0]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_the_cli_reads_a_measured_folder_takes_the_pixel_size_from_its_walls_and_writes_the_report(tube, tmp_path):
    """The walls in view pin the pixel size (ε = 0 ± 0.003), so an edge offset is no longer its twin."""
    _, nh, _ = tube
    write_batch(batch(nh, 1, edge_um=0.6), tmp_path / "measured")
    out = tmp_path / "diagnosis"
    args = ["diagnose", str(tmp_path / "measured"), "--law", "nh", "--out", str(out)]
    result = CliRunner().invoke(app, [*args, "--hypothesis", "edge-offset", "--hypothesis", "pixel-size",
                                      "--hypothesis", "blur"])
    assert result.exit_code == 0, result.output
    document = json.loads((out / "diagnosis.json").read_text())
    assert document["verdict"] == "missing-physics" and document["named"] == "edge-offset", document["words"]
    by_name = {h["name"]: h for h in document["hypotheses"]}
    assert by_name["edge-offset"]["low"] < 0.6 < by_name["edge-offset"]["high"]
    assert "measured apart" in by_name["pixel-size"]["note"] and not by_name["pixel-size"]["significant"]
    assert document["Gs_before"]["value"] > 0 and document["Gs_after"]["value"] > 0
    assert {"front tip", "flanks"} <= {r["region"] for r in document["regions_before"]}
    assert (out / "residuals.png").stat().st_size > 0 and (out / "gs_lambda.png").stat().st_size > 0
    bad = CliRunner().invoke(app, [*args, "--known", "pixel-size=0"])
    assert bad.exit_code == 2 and "NAME=VALUE±SD" in bad.output
    unknown = CliRunner().invoke(app, [*args, "--hypothesis", "phlogiston"])
    assert unknown.exit_code == 2 and "registered" in unknown.output


def test_the_cli_measures_a_recording_first_and_says_one_capsule_cannot_be_diagnosed(tmp_path):
    runner = CliRunner()
    src = tmp_path / "render"
    result = runner.invoke(app, ["render", "chart", "--law", "nh", "--size-ratio", "1.0", "--ca", "0.04",
                                 "--frames", "8", "--rows", "160", "--cols", "512", "--out", str(src)])
    assert result.exit_code == 0, result.output
    out = tmp_path / "diagnosis"
    result = runner.invoke(app, ["diagnose", str(src / "frames.tif"), "--meta", str(src / "meta.yaml"), "--out",
                                 str(out), "--hypothesis", "edge-offset"])
    assert result.exit_code == 0, result.output
    assert (out / "measure" / "measurements.csv").exists() and (out / "measure" / "contours" / "0.csv").exists()
    document = json.loads((out / "diagnosis.json").read_text())
    assert document["verdict"] == "not-identifiable" and "at least 3 capsules" in document["words"]
    assert any("walls" in n for n in document["notes"])  # the rendered tube's walls were in view


def test_off_centre_reads_a_member_on_part_of_the_grid_as_a_difference_from_the_base_chart():
    """``off-centre`` with a depth-offset member covering part of the square chart's grid (where a capsule
    fits off the axis): its prediction is the base one plus the member's difference, linear in (x/ℓ)²,
    and exactly the base one at 0 although the member's own interpolant is not (three rows, four Ca)."""
    square = find_chart(shipped_charts(), law="nh", geometry="square", prestress=0.0)
    off_centre = hypotheses()["off-centre"]
    assert "--depth-offset 0.08" in off_centre.missing(Setting(square, ()))
    part = square.on_grid([0.85, 0.9, 0.95], [0.04, 0.06, 0.08, 0.1])
    data = dict(part.data, profile=1.01 * np.asarray(part.data["profile"]))  # 1 % larger 0.08ℓ off the axis
    attrs = dict(part.attrs, depth_offset=0.08)
    member = replace(part, key="member", attrs=attrs, data=dict(data, attrs=attrs),
                     observables=dict(part.observables, vo_over_V=0.99 * part.observables["vo_over_V"]))
    setting = Setting(square, (square, member))
    assert off_centre.missing(setting) is None
    point = Point(0.87, 0.05, ELL_UM)
    base = setting.base(point)
    own = stations(member.profile(point.size_ratio, point.capillary_number)) / 1.01
    assert np.abs(own - base.profile).max() > 1e-4  # the two grids' interpolants differ by more than ...
    assert np.abs(off_centre.predict(setting, point, 1e-12).profile - base.profile).max() < 1e-9  # ... cancelled
    quarter = off_centre.predict(setting, point, 0.04**2)  # (0.04 / 0.08)²: a quarter of the member's change
    assert np.abs(quarter.profile - 1.0025 * base.profile).max() < 3e-5  # measured 3.4e-6
    assert quarter.vo_over_V == pytest.approx(0.9975 * base.vo_over_V, rel=1e-4)
    with pytest.raises(OutsideChartError):
        off_centre.predict(setting, Point(1.1, 0.05, ELL_UM), 0.0016)  # beyond the member's a/ℓ
