"""Inverse analysis (capsulekit.inverse): measurements in, the paper's algorithm, the likelihood fit and its
coverage, the population verdicts, the chart choice, the CLI.

Capsules here are made from the shipped tube charts' own interpolant at points off their grid, so that
every number is known exactly; the identical twins simulated by the solver are in docs/inverse.md
(examples/inverse/make_measurements.py)."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from capsulekit.charts import find_chart, shipped_charts
from capsulekit.cli import app
from capsulekit.inverse import (
    MeasurementError,
    MissingChartError,
    infer,
    likelihood_fit,
    paper_fit,
    read_measurements,
)
from capsulekit.inverse.analysis import table_for
from capsulekit.inverse.paper import parachute_consistent
from capsulekit.inverse.table import ChartTable

ELL_UM = 30.0
MU = 1.0
GS = 0.036


@pytest.fixture(scope="module")
def charts():
    return {law: find_chart(shipped_charts(), law=law, geometry="circular") for law in ("nh", "sk")}


@pytest.fixture(scope="module")
def tables(charts):
    return {law: table_for(chart, resolution=False) for law, chart in charts.items()}


def row_from_chart(chart, name: str, a: float, ca: float, *, rng=None, edge_um: float = 0.3,
                   flow_rate: bool = True) -> dict:
    """A measurements row of a capsule at (a/ℓ, Ca) on ``chart``: its interpolated observables in µm,
    with Gaussian noise of ``edge_um`` (1 % on P, v_o, 2 % on Q) when ``rng`` is given."""
    q = chart.query(a, ca)
    V = GS * ca / MU
    exact = {"L_um": q["L"] * ELL_UM, "Lp_um": q["Lp"] * ELL_UM, "a_app_um": q["a_app"] * ELL_UM,
             "perimeter_um": q["perimeter"] * ELL_UM, "vo_mm_s": q["vo_over_V"] * V * 1e3,
             "flow_rate_ul_min": V * math.pi * (ELL_UM * 1e-6) ** 2 * 1e9 * 60}
    row = {"capsule": name, "channel": "circular", "ell_um": ELL_UM, "mu_Pa_s": MU, "mu_Pa_s_err": 1e-6}
    for key, value in exact.items():
        if key == "flow_rate_ul_min" and not flow_rate:
            continue
        sigma = {"perimeter_um": 0.01 * value, "vo_mm_s": 0.01 * value, "flow_rate_ul_min": 0.02 * value}.get(key, edge_um)
        row[key] = value + (rng.normal(0, sigma) if rng is not None else 0.0)
        row[f"{key}_err"] = sigma
    row["Lp_um"] = max(row["Lp_um"], 0.0)
    return row


def columns(rows: list[dict]) -> dict[str, list]:
    keys = list(dict.fromkeys(k for r in rows for k in r))
    return {k: [r.get(k, "") for r in rows] for k in keys}


def write_table(path: Path, rows: list[dict]) -> Path:
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    return path


# --- measurements in ---------------------------------------------------------------------------------

def test_a_bad_row_is_left_out_naming_its_row_and_column_and_the_rest_is_read(tmp_path, charts):
    good = row_from_chart(charts["nh"], "ok", 1.0, 0.03)
    bad = [dict(good, capsule="nan", L_um="nan"), dict(good, capsule="neg", vo_mm_s=-1.0),
           dict(good, capsule="deep", Lp_um=good["L_um"] * 1.1), dict(good, capsule="word", mu_Pa_s="glycerol"),
           dict(good, capsule="wide")]
    contours = tmp_path / "contours"
    contours.mkdir()
    (contours / "wide.csv").write_text("z_um,y_um\n" + "\n".join(f"{40 * math.cos(t):.3f},{40 * math.sin(t):.3f}"
                                                                  for t in np.linspace(0, 6.2, 50)))
    table = read_measurements(write_table(tmp_path / "m.csv", [good, *bad]), contours=contours)
    assert [c.capsule for c in table.capsules] == ["ok"]
    reasons = {r.capsule: (r.row, r.column, r.message) for r in table.rejected}
    assert reasons["nan"][:2] == (2, "L_um") and reasons["neg"][1] == "vo_mm_s"
    assert reasons["deep"][1] == "Lp_um" and "exceeds the length" in reasons["deep"][2]
    assert reasons["word"][1] == "mu_Pa_s" and "not a number" in reasons["word"][2]
    assert reasons["wide"][1] == "contour" and "wider than the channel" in reasons["wide"][2]


def test_a_missing_column_is_a_clear_error_and_every_input_form_reads_the_same(tmp_path, charts):
    rows = [row_from_chart(charts["nh"], f"c{k}", a, 0.03) for k, a in enumerate((0.9, 1.0))]
    with pytest.raises(MeasurementError, match="missing column.*vo_mm_s"):
        read_measurements({k: v for k, v in columns(rows).items() if k != "vo_mm_s"})
    with pytest.raises(MeasurementError, match="channel.*--geometry"):
        read_measurements({k: v for k, v in columns(rows).items() if k != "channel"})
    from_csv = read_measurements(write_table(tmp_path / "m.csv", rows))
    from_mapping = read_measurements(columns(rows))
    cols = columns(rows)
    structured = np.array(list(zip(*cols.values(), strict=True)),
                          dtype=[(k, "U16" if isinstance(v[0], str) else float) for k, v in cols.items()])

    class Frame:  # what the reader uses of a pandas DataFrame
        def __init__(self, data):
            self.data, self.columns = data, list(data)

        def __getitem__(self, key):
            return self.data[key]

    for other in (from_mapping, read_measurements(structured), read_measurements(Frame(cols))):
        assert len(other.capsules) == 2
        for a, b in zip(other.capsules, from_csv.capsules, strict=True):
            assert a.capsule == b.capsule and a.observed == pytest.approx(b.observed, rel=1e-12)


def test_width_and_depth_give_the_papers_ell_la_gives_lp_and_s_gives_a_app():
    table = read_measurements({"capsule": ["x"], "width_um": [57.5], "depth_um": [52.0], "L_um": [60.0],
                               "La_um": [55.0], "S_um2": [2000.0], "vo_mm_s": [3.0], "mu_Pa_s": [1.2]},
                              geometry="square")
    c = table.capsules[0]
    ell = math.sqrt(57.5 * 52.0) / 2
    assert c.ell_um == pytest.approx(ell) and any("√(W h)/2" in n for n in c.notes)
    assert c.observed["Lp"] == pytest.approx(5.0 / ell)
    assert c.observed["a_app"] == pytest.approx((3 * ell * 2000.0 / (2 * math.pi)) ** (1 / 3) / ell)


# --- the paper's algorithm ---------------------------------------------------------------------------

def test_the_paper_tolerances_on_the_parachute_depth():
    chart = np.array([0.0, 0.04, 0.06, 0.12, 0.3])
    assert parachute_consistent(0.02, chart).tolist() == [True, True, False, False, False]
    assert parachute_consistent(0.08, chart).tolist() == [False, True, True, True, False]  # ±50 %
    assert parachute_consistent(0.15, chart).tolist() == [False, False, False, True, False]  # ±25 %
    assert parachute_consistent(0.28, chart).tolist() == [False, False, False, False, True]  # ±15 %


@pytest.mark.parametrize(("law", "a", "ca"), [("nh", 0.93, 0.083), ("nh", 1.07, 0.043), ("sk", 1.02, 0.17)])
def test_the_paper_algorithm_recovers_a_parachuted_capsule_made_from_the_chart(charts, tables, law, a, ca):
    capsule = read_measurements(columns([row_from_chart(charts[law], "x", a, ca)])).capsules[0]
    fit = paper_fit(tables[law], capsule)
    assert fit.status == "fitted"
    assert fit.size_ratio == pytest.approx(a, rel=0.02)
    assert fit.ca_low <= ca <= fit.ca_high and fit.ca == pytest.approx(ca, rel=0.15)
    assert fit.Gs_N_m == pytest.approx(GS, rel=0.15)


def test_the_paper_algorithm_says_no_intersection_and_outside_chart(charts, tables):
    row = row_from_chart(charts["nh"], "x", 1.0, 0.04)
    short = dict(row, capsule="short", L_um=row["L_um"] * 0.8, Lp_um=0.35 * ELL_UM)
    huge = dict(row, capsule="huge", a_app_um=1.6 * ELL_UM, L_um=4.0 * ELL_UM)
    fits = {c.capsule: paper_fit(tables["nh"], c) for c in read_measurements(columns([short, huge])).capsules}
    assert fits["short"].status == "no intersection" and "do not intersect" in fits["short"].message
    assert fits["huge"].status == "outside chart" and "nearest chart point" in fits["huge"].message


# --- the likelihood fit ------------------------------------------------------------------------------

@pytest.mark.parametrize(("law", "a", "ca"), [("nh", 0.955, 0.027), ("nh", 1.12, 0.035), ("sk", 0.91, 0.13)])
def test_the_likelihood_fit_lands_on_a_noise_free_capsule(charts, tables, law, a, ca):
    capsule = read_measurements(columns([row_from_chart(charts[law], "x", a, ca)])).capsules[0]
    fit = likelihood_fit(tables[law], capsule)
    assert fit.status == "fitted" and fit.chi2 < 0.05  # the fine grid's bilinear reading only
    assert fit.size_ratio == pytest.approx(a, abs=0.002) and fit.ca == pytest.approx(ca, rel=0.015)
    assert fit.Gs_low_N_m <= GS <= fit.Gs_high_N_m and fit.Gs_N_m == pytest.approx(GS, rel=0.03)
    assert fit.dof == 3 and set(fit.residuals) == {"L", "Lp", "a_app", "perimeter", "vo_over_V"}


def test_the_likelihood_fit_on_the_whole_contour(charts, tables, tmp_path):
    a, ca = 1.04, 0.041
    contour = charts["nh"].profile(a, ca) * ELL_UM
    folder = tmp_path / "contours"
    folder.mkdir()
    write_table(folder / "x.csv", [{"z_um": z + 3.0, "y_um": y} for z, y in contour])  # any axial origin
    capsule = read_measurements(columns([row_from_chart(charts["nh"], "x", a, ca)]), contours=folder).capsules[0]
    fit = likelihood_fit(tables["nh"], capsule)
    assert fit.uses_contour and fit.status == "fitted"
    assert fit.size_ratio == pytest.approx(a, abs=0.003) and fit.ca == pytest.approx(ca, rel=0.03)
    assert fit.ca_low <= ca <= fit.ca_high


def test_the_likelihood_intervals_cover_the_truth_at_their_nominal_rate(charts, tables):
    """300 noise draws of one capsule, the chart's own error set to zero (the draws have none): the 68 %
    intervals of Ca and G_s cover the truth 68 % ± 3 standard errors of the time."""
    table = replace(tables["nh"], model_error=dict.fromkeys(tables["nh"].model_error, 0.0), excess={})
    a, ca = 1.0, 0.045
    rng = np.random.default_rng(7)
    rows = [row_from_chart(charts["nh"], f"d{k}", a, ca, rng=rng) for k in range(300)]
    fits = [likelihood_fit(table, c) for c in read_measurements(columns(rows)).capsules]
    for low, high, truth in (("ca_low", "ca_high", ca), ("Gs_low_N_m", "Gs_high_N_m", GS)):
        covered = np.mean([getattr(f, low) <= truth <= getattr(f, high) for f in fits])
        assert 0.68 - 0.081 <= covered <= 0.68 + 0.081, (low, covered)


def test_a_uniform_excess_fits_as_the_one_number_it_adds_to(charts, tables, tmp_path):
    """The likelihood's normalisation is a constant where the chart's error is: an excess e everywhere
    gives the fit of the one error √(s² + e²), to rounding — with the scalars and with a contour."""
    plain = replace(tables["nh"], excess={})
    extra = {"L": 0.02, "Lp": 0.015, "a_app": 0.004, "perimeter": 0.02, "vo_over_V": 0.01, "Lambda": 0.002}
    uniform = replace(plain, excess={n: np.full(plain.values[n].shape, e) for n, e in extra.items()})
    summed = replace(plain, model_error={n: math.hypot(plain.model_error[n], e) for n, e in extra.items()})
    row = row_from_chart(charts["nh"], "x", 1.02, 0.035, rng=np.random.default_rng(5))
    folder = tmp_path / "contours"
    folder.mkdir()
    contour = charts["nh"].profile(1.02, 0.035) * ELL_UM
    write_table(folder / "x.csv", [{"z_um": z, "y_um": y + 0.1 * math.sin(3 * z / ELL_UM)} for z, y in contour])
    for contours in (None, folder):
        capsule = read_measurements(columns([row]), contours=contours).capsules[0]
        one, other = likelihood_fit(uniform, capsule), likelihood_fit(summed, capsule)
        assert one.uses_contour == (contours is not None)
        for key in ("size_ratio", "ca", "ca_low", "ca_high", "size_ratio_low", "size_ratio_high", "Gs_N_m", "chi2"):
            assert getattr(one, key) == pytest.approx(getattr(other, key), rel=1e-10), key
        assert one.residuals == pytest.approx(other.residuals, rel=1e-10)


def test_a_fit_is_not_drawn_to_where_the_chart_states_a_large_error(charts, tables):
    """A chart stating a huge error far from the truth (Ca 0.06–0.07 for a capsule at 0.03): there the
    residuals' χ² alone is smaller than at the best fit, so a fit weighing each point by the chart's
    error there would go there; weighed by the chart's error over its own region, the fit and its
    interval are those of the chart without that error."""
    plain = replace(tables["nh"], excess={})
    far = (plain.capillary_numbers >= 0.06) & (plain.capillary_numbers <= 0.07)
    excess = {n: np.where(far[None, :], 10 * plain.model_error[n] + 1.0, 0.0) * np.ones(plain.values[n].shape)
              for n in plain.model_error}
    stated = replace(plain, excess=excess)
    a, ca = 1.0, 0.03
    capsule = read_measurements(columns([row_from_chart(charts["nh"], "x", a, ca, rng=np.random.default_rng(11))])).capsules[0]
    fit, before = likelihood_fit(stated, capsule), likelihood_fit(plain, capsule)
    misfit = sum((capsule.observed[n] - stated.values[n][:, far]) ** 2
                 / (capsule.error[n] ** 2 + stated.model_error[n] ** 2 + stated.excess[n][:, far] ** 2) for n in capsule.observed)
    assert np.nanmin(misfit) < 0.1 * fit.chi2  # the trap is there
    assert fit.ca == pytest.approx(ca, rel=0.1) and fit.size_ratio == pytest.approx(a, abs=0.01)
    for key in ("size_ratio", "ca", "ca_low", "ca_high", "chi2"):
        assert getattr(fit, key) == pytest.approx(getattr(before, key), rel=1e-12), key


def test_the_charts_state_a_larger_error_where_they_interpolate_worse():
    """The shipped charts' local interpolation error (ChartTable.excess): never below the one number
    per observable where smooth, zero over a good part of each chart, and, on the square NH chart
    without its resolution error, several times larger next to Ca_max than inside."""
    for geometry in ("square", "circular"):
        for law in ("nh", "sk"):
            table = table_for(find_chart(shipped_charts(), law=law, geometry=geometry), resolution=False)
            for name in ("L", "Lp", "a_app", "vo_over_V"):
                excess = table.excess[name][table.inside]
                assert (excess >= 0).all() and 0.2 < np.mean(excess == 0) < 1, (geometry, law, name)
    table = table_for(find_chart(shipped_charts(), law="nh", geometry="square"), resolution=False)
    error = np.hypot(table.model_error["L"], table.excess["L"])
    assert np.max(np.where(table.inside, error, 0)) > 3 * table.model_error["L"]


def test_in_the_cells_of_the_parachutes_onset_the_chart_states_its_leave_one_out_over_two(monkeypatch):
    """ChartTable's varying error takes the leave-one-out over LOO_AT_ONSET (2) in the chart's cells
    that hold the parachute's onset (charts.accuracy.onset_cells: a convex rear and a parachute among
    their four nodes) and over LOO_TO_INTERPOLATION (4) elsewhere: twice as large there where it is
    above the chart-wide number, the same elsewhere."""
    from test_charts import synthetic_chart

    import capsulekit.inverse.table as table_module
    from capsulekit.charts.accuracy import onset_cells

    a, ca = np.linspace(0.8, 1.2, 9), np.linspace(0.01, 0.15, 15)
    chart = synthetic_chart(lambda a, ca: np.maximum(0.0, ca - 0.06 * a), a, ca)  # L_p 0 below Ca 0.06 a/ℓ
    onset = ChartTable.from_chart(chart, resolution=False)
    cells = onset_cells(chart, onset.size_ratios, onset.capillary_numbers)
    monkeypatch.setattr(table_module, "onset_cells", lambda c, a, ca: np.zeros((len(a), len(ca)), bool))
    plain = ChartTable.from_chart(chart, resolution=False)
    error = {t: np.hypot(t.model_error["Lp"], t.excess["Lp"]) for t in (onset, plain)}
    above = cells & (plain.excess["Lp"] > 0) & onset.inside
    elsewhere = ~cells & onset.inside
    assert above.sum() > 1000 and elsewhere.sum() > 1000
    assert error[onset][above] == pytest.approx(2 * error[plain][above], rel=1e-12)
    assert error[onset][elsewhere] == pytest.approx(error[plain][elsewhere], rel=1e-12)


def test_a_fit_where_the_parachute_forms_says_so(charts, tables):
    """A capsule whose 68 % region reaches a chart cell of the parachute's onset is told so in its
    message (the tube chart: without the 3D charts' L_p clause); one in the chart's interior is not."""
    from capsulekit.inverse.likelihood import ONSET_NOTE, ONSET_NOTE_3D

    table = tables["nh"]
    i, j = np.argwhere(table.onset & table.inside)[len(np.argwhere(table.onset & table.inside)) // 2]
    for (a, ca), at_onset in (((table.size_ratios[i], table.capillary_numbers[j]), True), ((1.0, 0.08), False)):
        capsule = read_measurements(columns([row_from_chart(charts["nh"], "x", a, ca)])).capsules[0]
        fit = likelihood_fit(table, capsule)
        assert fit.status == "fitted" and (ONSET_NOTE in fit.message) == at_onset, (a, ca, fit.message)
        assert ONSET_NOTE_3D not in fit.message
        assert table.at_onset(np.array([fit.size_ratio]), np.array([fit.ca])) == at_onset
    square = find_chart(shipped_charts(), law="nh", geometry="square")
    row = {**row_from_chart(square, "y", 1.0, 0.0125, flow_rate=False), "channel": "square"}  # an onset cell
    fit = likelihood_fit(table_for(square, resolution=False), read_measurements(columns([row])).capsules[0])
    assert fit.status == "fitted" and f"{ONSET_NOTE}, {ONSET_NOTE_3D}" in fit.message


def test_a_capsule_at_the_domains_edge_is_fitted_on_the_truth_with_its_g_s(charts, tables, tmp_path):
    """Noise-free capsules at the NH tube chart's Ca_max, where its error is largest: the fit lands on
    the truth with the truth in its interval (letting the error vary over the χ² surface with the
    Gaussian's normalisation put (0.9, 0.11) at Ca 0.0995, its interval excluding 0.11), and a contour
    fit there, without a flow rate, has its G_s and Λ (they were NaN: a fine-table reading between a node
    inside the domain and one outside)."""
    chart, table = charts["nh"], tables["nh"]
    folder = tmp_path / "contours"
    folder.mkdir()
    for a in (0.9, 1.04, 1.15):
        ca = chart.ca_bounds(a)[1]
        row = row_from_chart(chart, "x", a, ca, flow_rate=False)
        write_table(folder / "x.csv", [{"z_um": z, "y_um": y} for z, y in chart.profile(a, ca) * ELL_UM])
        for contours in (None, folder):
            fit = likelihood_fit(table, read_measurements(columns([row]), contours=contours).capsules[0])
            assert fit.status == "fitted" and fit.uses_contour == (contours is not None)
            assert fit.ca_low <= ca * (1 + 1e-9) and fit.ca_high >= ca * 0.99, (a, contours, fit.ca_low, fit.ca_high)
            assert fit.Gs_low_N_m <= GS <= fit.Gs_high_N_m, (a, contours, fit.Gs_N_m)
            assert math.isfinite(fit.Lambda) and math.isfinite(fit.vo_over_V)
            if a == 0.9:  # where the rows' Ca_max falls steeply (0.14, 0.11, 0.10): the chart errs most
                assert fit.chart_error["L"] > 5 * table.model_error["L"]


# --- populations, laws, charts -----------------------------------------------------------------------

def test_an_nh_population_is_flat_under_nh_falls_under_sk_and_prefers_nh(charts):
    """Two noisy draws at each of ten points: one draw each left ΔAIC between 1.5 and 12.5 over seeds 3–7
    (the threshold of "prefers" is 2), two give 6.2–21.8."""
    rng = np.random.default_rng(3)
    points = [(0.9, 0.07), (0.93, 0.03), (0.96, 0.06), (1.0, 0.045), (1.02, 0.025), (1.05, 0.05),
              (1.08, 0.035), (1.1, 0.042), (1.13, 0.03), (1.16, 0.022)]
    rows = [row_from_chart(charts["nh"], f"c{k}", a, ca, rng=rng) for k, (a, ca) in enumerate(points + points)]
    result = infer(read_measurements(columns(rows)), ["nh", "sk"], charts=list(charts.values()),
                   methods=("likelihood",), resolution=False)
    nh, sk = result.population("nh", "likelihood"), result.population("sk", "likelihood")
    assert not nh.trends[0].drifts and nh.Gs_low_N_m <= GS * 1.02 and nh.Gs_high_N_m >= GS * 0.98
    assert sk.trends[0].drifts and sk.trends[0].slope < 0 and "falls" in sk.verdict
    assert result.comparison is not None and result.comparison.preferred == "nh"
    assert result.comparison.delta_chi2 > 2 and "prefers nh over sk" in result.verdict()


def test_laws_compared_in_one_call_are_fitted_under_one_noise_model(charts):
    """The tube charts state different resolution errors (NH's L 0.035ℓ, SK's 0.015ℓ): fitted together,
    each law weighs its residuals by the larger, as if told so alone, so that their χ² compare (each
    chart's locally larger interpolation error left out here: it is each law's own)."""
    rows = [row_from_chart(charts["nh"], f"c{k}", a, ca, rng=np.random.default_rng(k))
            for k, (a, ca) in enumerate([(0.95, 0.04), (1.05, 0.03), (1.1, 0.05)])]
    measurements = read_measurements(columns(rows))
    own = {law: table_for(chart).model_error for law, chart in charts.items()}
    assert own["nh"]["L"] > 1.5 * own["sk"]["L"]
    common = {name: max(own["nh"][name], own["sk"][name]) for name in own["nh"]}
    together = infer(measurements, ["nh", "sk"], charts=list(charts.values()), methods=("likelihood",),
                     local_error=False)
    for law in ("nh", "sk"):
        told = infer(measurements, [law], charts=list(charts.values()), methods=("likelihood",), model_error=common)
        alone = infer(measurements, [law], charts=list(charts.values()), methods=("likelihood",), local_error=False)
        chi2 = [f.chi2 for f in together.fits_of(law, "likelihood")]
        assert chi2 == pytest.approx([f.chi2 for f in told.fits_of(law, "likelihood")], rel=1e-12)
        if law == "sk":  # its own, smaller error weighs the same residuals more
            assert all(a > b for a, b in zip([f.chi2 for f in alone.fits_of(law, "likelihood")], chi2, strict=True))


def test_a_law_without_a_chart_is_refused_with_the_command_that_builds_one(charts):
    table = read_measurements(columns([row_from_chart(charts["nh"], "x", 1.0, 0.03)]))
    with pytest.raises(MissingChartError, match="capsulekit chart build --law yeoh --geometry circular") as refused:
        infer(table, ["yeoh"], charts=list(charts.values()))
    from capsulekit.cli import _grid  # the command it prints is one the CLI takes

    words = str(refused.value).split("capsulekit chart build")[1].split()
    grid = {words[k]: _grid(words[k + 1], words[k]) for k in range(len(words) - 1) if words[k] in ("--size-ratios", "--ca")}
    assert grid["--size-ratios"][0] == 0.85 and grid["--size-ratios"][-1] == 1.2 and len(grid["--ca"]) > 10
    with pytest.raises(MissingChartError, match="unknown law 'mooney'"):
        infer(table, ["mooney"], charts=list(charts.values()))


def test_infer_cli_writes_the_tables_figure_and_verdict_and_refuses_bad_input(tmp_path, charts):
    rows = [row_from_chart(charts["nh"], f"c{k}", a, ca) for k, (a, ca) in enumerate([(0.95, 0.05), (1.05, 0.04),
                                                                                      (1.1, 0.03)])]
    path = write_table(tmp_path / "m.csv", rows)
    out = tmp_path / "out"
    runner = CliRunner()
    result = runner.invoke(app, ["infer", str(path), "--law", "nh", "--law", "sk", "--out", str(out), "--no-overlays"])
    assert result.exit_code == 0, result.output
    with open(out / "capsules.csv") as handle:
        table = list(csv.DictReader(handle))
    assert len(table) == 3 * 2 * 2  # capsules × laws × methods
    for column in ("capsule", "law", "method", "size_ratio", "ca", "ca_low", "ca_high", "Gs_N_m", "Gs_low_N_m",
                   "Gs_high_N_m", "Lambda", "status"):
        assert column in table[0]
    summary = json.loads((out / "population.json").read_text())
    assert summary["comparison"]["preferred"] in ("nh", "sk") and summary["verdict"]
    assert (out / "fig10.png").stat().st_size > 10_000 and (out / "report.html").exists()
    bad = runner.invoke(app, ["infer", str(tmp_path / "missing.csv"), "--law", "nh", "--out", str(out)])
    assert bad.exit_code == 2 and "cannot read the measurements file" in bad.output and "Traceback" not in bad.output
    one = runner.invoke(app, ["infer", str(path), "--law", "nh", "--method", "likelihood", "--no-local-error",
                              "--out", str(tmp_path / "one"), "--no-overlays"])
    assert one.exit_code == 0, one.output
    with open(tmp_path / "one" / "capsules.csv") as handle:
        chi2 = [float(r["chi2"]) for r in csv.DictReader(handle)]
    python = infer(read_measurements(path), ["nh"], charts=list(charts.values()), methods=("likelihood",), local_error=False)
    assert chi2 == pytest.approx([f.chi2 for f in python.fits], rel=1e-6)
