"""Charts over an extra dimension (capsulekit.charts.family): a prestress family of tiny tube charts
built by one ``chart build --prestress 0,0.02,0.04``, the chart in between, and the inverse held at
a prestress."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from capsulekit.charts import OutsideChartError, read_charts
from capsulekit.charts.family import chart_at, chart_parameter, family, parse_law, select_chart
from capsulekit.cli import app
from capsulekit.errors import ParameterError
from capsulekit.inverse.analysis import MissingChartError, build_command, choose_chart

ARGS = ["chart", "build", "--law", "nh", "--geometry", "circular", "--nodes", "13", "--size-ratios", "0.8,0.9",
        "--ca", "0.03:0.09:0.03", "--workers", "2", "--prestress", "0,0.02,0.04"]


@pytest.fixture(scope="module")
def charts(tmp_path_factory):
    path = tmp_path_factory.mktemp("family") / "family.h5"
    result = CliRunner().invoke(app, [*ARGS, "--out", str(path)], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    assert "3 charts, one after the other" in result.output
    return read_charts(path)


def test_one_build_makes_one_chart_per_prestress_on_the_same_grid(charts):
    assert sorted(chart_parameter(c, "prestress") for c in charts) == [0.0, 0.02, 0.04]
    assert all(c.steady.all() for c in charts)
    by = {chart_parameter(c, "prestress"): c for c in charts}
    assert "prestress" not in by[0.0].attrs  # the paper's model keeps its key (and its shipped charts)
    # the prestress reached the runs: 4 % inflation moves L by several per cent (either way: the NH
    # membrane is stiffer in shear but softer in area once stretched; docs/physics-effects.md)
    assert np.abs(by[0.04].observables["L"] - by[0.0].observables["L"]).max() > 0.03


def test_the_chart_between_two_members_is_close_to_the_member_left_out(charts):
    outer = [(v, c) for v, c in family(charts, "prestress", charts[0]) if v != 0.02]
    middle = next(c for c in charts if chart_parameter(c, "prestress") == 0.02)
    blended = chart_at(outer, "prestress", 0.02)
    assert blended.attrs["prestress"] == 0.02 and len(blended.attrs["blended_from"]) == 2
    span = np.abs(outer[1][1].observables["L"] - outer[0][1].observables["L"]).max()
    error = np.abs(blended.observables["L"] - middle.observables["L"]).max()
    # linear between 0 and 0.04 across the parachute's disappearance (L_p 0.15 → 0 at Ca 0.03): measured
    # 13 % of the span at 13 nodes; a family must be dense where the parachute comes and goes
    assert error < 0.15 * span
    assert blended.query(0.85, 0.05)["L"] == pytest.approx(middle.query(0.85, 0.05)["L"], abs=0.15 * span)
    assert chart_at(outer, "prestress", 0.0) is outer[0][1]  # a member's value: the member itself
    with pytest.raises(OutsideChartError, match="outside the charts' range"):
        chart_at(outer, "prestress", 0.05)


def test_the_interpolation_in_the_parameter_is_exact_on_quadratics_and_needs_every_member_steady():
    from capsulekit.charts import OBSERVABLES, Chart

    def member(alpha, steady):
        a, ca = np.meshgrid([0.8, 0.9, 1.0], [0.02, 0.04, 0.06, 0.08], indexing="ij")
        values = np.where(steady, a + ca + 3 * alpha - 40 * alpha**2, np.nan)
        data = {"attrs": {"law": "nh", "geometry": "square", "solver": "3d", "nodes": 642, "law_parameters": "{}",
                          "physics": "{}", **({"prestress": alpha} if alpha else {})},
                "size_ratio": a[:, 0], "capillary_number": ca[0], "steady": steady.astype(np.int8),
                "outcome": np.where(steady, b"steady", b"no-steady-state"), "profile": np.zeros((3, 4, 8, 2)),
                "section": np.zeros((3, 4, 8, 2)), **{f"observables/{k}": values for k in OBSERVABLES}}
        return Chart.from_group(data, f"m{alpha}")

    steady = np.ones((3, 4), bool)
    short = steady.copy()
    short[2, 3] = False  # the stiffer member has no steady state there
    members = family([member(0.0, steady), member(0.05, steady), member(0.1, short)], "prestress", member(0.0, steady))
    assert [v for v, _ in members] == [0.0, 0.05, 0.1]
    at = chart_at(members, "prestress", 0.03)
    a, ca = np.meshgrid([0.8, 0.9, 1.0], [0.02, 0.04, 0.06, 0.08], indexing="ij")
    expected = a + ca + 3 * 0.03 - 40 * 0.03**2
    assert np.allclose(at.observables["L"][short], expected[short], rtol=1e-12)
    assert not at.steady[2, 3] and np.isnan(at.observables["L"][2, 3])


def _synthetic(a_values, ca_values, field, **physics):
    from capsulekit.charts import OBSERVABLES, Chart

    a, ca = np.meshgrid(a_values, ca_values, indexing="ij")
    values = field(a, ca)
    turn = np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
    profile = values[..., None, None] * np.stack([np.cos(turn), np.sin(turn)], axis=-1)  # circles of radius L
    data = {"attrs": {"law": "nh", "geometry": "square", "solver": "3d", "nodes": 642, "law_parameters": "{}",
                      "physics": "{}", **physics},
            "size_ratio": a[:, 0], "capillary_number": ca[0], "steady": np.ones(a.shape, np.int8),
            "outcome": np.full(a.shape, b"steady"), "profile": profile, "section": profile.copy(),
            **{f"observables/{k}": values for k in OBSERVABLES}}
    return Chart.from_group(data, f"c{sorted(physics.items())}{len(a_values)}")


def test_a_member_on_part_of_the_grid_moves_the_full_chart_by_its_difference_in_the_square_of_an_offset():
    """A depth-offset member built on a sub-grid (where a capsule fits off the axis): the chart between is
    the centred chart's grid, its values the centred ones plus the member's difference (interpolated by
    the member's own interpolant) times x²/x_m², steady only inside the member's domain."""
    centred = _synthetic([0.8, 0.9, 1.0, 1.1], [0.02, 0.03, 0.04, 0.05, 0.06, 0.08],
                         lambda a, ca: 1 + a**3 + 20 * ca**3)  # a field the coarse grid interpolates badly
    change = lambda a, ca: 0.3 * a - 2.0 * ca + 0.1  # linear: the coarse interpolant is exact
    member = _synthetic([0.8, 0.9, 1.0], [0.02, 0.04, 0.06], lambda a, ca: 1 + a**3 + 20 * ca**3 + change(a, ca),
                        depth_offset=0.1)
    members = family([member, centred], "depth_offset", centred)
    assert [v for v, _ in members] == [0.0, 0.1]
    between = chart_at(members, "depth_offset", 0.05)
    assert np.allclose(between.size_ratios, centred.size_ratios)
    a, ca = np.meshgrid(centred.size_ratios, centred.capillary_numbers, indexing="ij")
    inside = (a <= 1.0) & (ca <= 0.06)
    assert (between.steady == inside).all()
    expected = 1 + a**3 + 20 * ca**3 + 0.25 * change(a, ca)  # (0.05 / 0.1)²
    assert np.allclose(between.observables["L"][inside], expected[inside], rtol=0, atol=1e-12)
    assert np.allclose(between.values("profile")[inside][:, 2, 1], expected[inside], atol=1e-12)
    # at the member's own value the chart is on the full grid too (the member itself is not)
    at_member = chart_at(members, "depth_offset", 0.1)
    assert at_member.steady.shape == centred.steady.shape
    assert np.allclose(at_member.observables["L"][inside], (expected + 0.75 * change(a, ca))[inside], atol=1e-12)
    # a chart on a grid neither inside nor around the others' is no member
    other = _synthetic([0.85, 0.95], [0.02, 0.04], lambda a, ca: a + ca, depth_offset=0.05)
    assert [v for v, _ in family([member, centred, other], "depth_offset", centred)] == [0.0, 0.1]
    with pytest.raises(OutsideChartError, match="outside"):
        chart_at(members, "depth_offset", 0.12)


def test_the_selection_defaults_to_the_papers_model_and_interpolates_when_asked(charts):
    assert chart_parameter(select_chart(charts, "nh", "circular"), "prestress") == 0.0
    assert chart_parameter(select_chart(charts, "nh", "circular", prestress=0.04), "prestress") == 0.04
    between = select_chart(charts, "nh", "circular", prestress=0.03)
    assert between is not None and between.attrs["prestress"] == 0.03
    assert len(between.attrs["blended_from"]) == 3  # quadratic through the three members
    assert select_chart(charts, "nh", "circular", prestress=0.08) is None
    assert choose_chart(charts, "nh", "circular", prestress=0.03).key.endswith("@prestress=0.03")
    with pytest.raises(MissingChartError, match="--prestress 0.08"):
        choose_chart(charts, "nh", "circular", prestress=0.08)
    with pytest.raises(MissingChartError, match="no sk chart"):
        choose_chart(charts, "sk:C=2", "circular")


def test_a_blended_chart_has_its_own_leave_one_out_error_so_the_inverse_can_hold_it(charts):
    """A chart between members is what ``infer --prestress 0.03`` fits on, with its resolution error
    (this was a KeyError: the leave-one-out rebuilt the chart from file datasets a blend has not)."""
    from capsulekit.inverse.table import model_errors

    between = select_chart(charts, "nh", "circular", prestress=0.03)
    errors = model_errors(between, ("L", "Lp"), resolution=True)
    assert errors["L"] > 0 and np.isfinite(errors["Lp"])


def test_a_blended_chart_carries_the_largest_stored_error_of_the_members_that_measured_one(charts):
    """A family whose base chart measured its resolution (the shipped ones: the paper's chart only) lends
    it to the charts between members, so that the base model and a refit on the family weigh the same
    discretisation (a blend without it fitted the contours at a smaller σ than the base)."""
    import json
    from dataclasses import replace

    from capsulekit.charts.family import family

    base = next(c for c in charts if chart_parameter(c, "prestress") == 0.0)
    stored = {"L": 0.01, "vo_over_V": 0.002, "finer_nodes": 25}
    lent = {**stored, "borrowed_from": "another chart"}  # a shipped member's note of where its error came from
    measured = [replace(c, attrs={**c.attrs, "resolution_error": json.dumps(lent)}) if c is base else c for c in charts]
    members = family(measured, "prestress", base)
    between = chart_at(members, "prestress", 0.03)
    assert between.attrs["resolution_error"] == stored and "steady_error" not in between.attrs
    both = [replace(c, attrs={**c.attrs, "resolution_error": json.dumps({"L": 0.02, "Lp": 0.001})})
            if chart_parameter(c, "prestress") == 0.04 else c for c in measured]
    assert chart_at(family(both, "prestress", base), "prestress", 0.03).attrs["resolution_error"] == {
        "L": 0.02, "Lp": 0.001, "vo_over_V": 0.002, "finer_nodes": 25}
    assert "resolution_error" not in chart_at(family(charts, "prestress", base), "prestress", 0.03).attrs


def test_find_chart_takes_the_papers_model_from_a_family(charts):
    from capsulekit.charts import find_chart

    assert chart_parameter(find_chart(charts, law="nh", geometry="circular"), "prestress") == 0.0
    assert chart_parameter(find_chart(charts, law="nh", geometry="circular", prestress=0.04), "prestress") == 0.04
    result = CliRunner().invoke(app, ["chart", "query", str(charts[0].source), "--law", "nh", "--geometry",
                                      "circular", "--size-ratio", "0.85", "--ca", "0.05"])
    assert result.exit_code == 0, result.output  # the family's α = 0 member, no ambiguity


def test_the_query_verb_reads_a_family_at_a_prestress(charts):
    result = CliRunner().invoke(app, ["chart", "query", str(charts[0].source), "--law", "nh", "--geometry",
                                      "circular", "--size-ratio", "0.85", "--ca", "0.05", "--prestress", "0.01"])
    assert result.exit_code == 0, result.output
    assert '"prestress": 0.01' in result.output


def test_laws_with_parameters_are_named_like_on_the_command_line():
    assert parse_law("nh") == ("nh", {})
    assert parse_law("sk:C=2") == ("sk", {"area_ratio": 2.0})
    assert parse_law("SK") == ("sk", {})
    assert parse_law("es:K=10") == ("es", {"dilatation_ratio": 10.0})
    with pytest.raises(ParameterError):
        parse_law("sk:D=2")
    with pytest.raises(ParameterError, match="NAME:PARAM=VALUE"):
        parse_law("sk:C=two")
    assert "--law-param area_ratio=2" in build_command("sk:C=2", "square")
    assert "--prestress 0.02" in build_command("nh", "square", prestress=0.02)


def test_listed_law_parameters_and_aspect_ratios_make_one_chart_each(tmp_path):
    from capsulekit.cli import _law_parameter_lists

    assert _law_parameter_lists(["K=1,3", "C=2"]) == [{"K": 1.0, "C": 2.0}, {"K": 3.0, "C": 2.0}]
    assert _law_parameter_lists([]) == [{}]
    path = tmp_path / "es.h5"
    result = CliRunner().invoke(app, ["chart", "build", "--law", "es", "--law-param", "K=1,10", "--geometry", "circular",
                                      "--nodes", "13", "--size-ratios", "0.8", "--ca", "0.05", "--workers", "1",
                                      "--out", str(path)], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    assert sorted(chart_parameter(c, "dilatation_ratio") for c in read_charts(path)) == [1.0, 10.0]
    result = CliRunner().invoke(app, ["chart", "build", "--law", "nh", "--geometry", "square", "--width-over-depth",
                                      "1,2", "--size-ratios", "0.8", "--ca", "0.05", "--out", str(tmp_path / "x.h5")])
    assert result.exit_code == 2 and "rectangular" in result.output  # W/h 2 made a spec, refused for a square
    result = CliRunner().invoke(app, ["chart", "build", "--law", "es", "--law-param", "K=one", "--size-ratios", "0.8",
                                      "--ca", "0.05", "--out", str(tmp_path / "x.h5")])
    assert result.exit_code == 2 and "--law-param" in result.output


def test_a_member_seeded_by_the_papers_chart_lands_on_the_member_built_along_its_rows(charts, tmp_path):
    """``chart build --prestress 0.02 --seed FILE``: every case starts from the α = 0 chart's steady shape
    at its own grid point, all side by side, and ends on the steady state the row-by-row build found."""
    from dataclasses import replace

    from capsulekit.charts import ChartFileError, ChartSpec, build_chart, find_seed

    source = charts[0].source
    paper = next(c for c in charts if chart_parameter(c, "prestress") == 0.0)
    chained = next(c for c in charts if chart_parameter(c, "prestress") == 0.02)
    path = tmp_path / "seeded.h5"
    result = CliRunner().invoke(app, [*ARGS[:-1], "0.02", "--seed", str(source), "--seed-key", paper.key,
                                      "--out", str(path)], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    assert f"seeded by {paper.key}" in result.output
    (seeded,) = read_charts(path)
    assert seeded.key == chained.key and seeded.attrs["seed"] == paper.key
    assert seeded.steady.all()
    starts = np.asarray(seeded.data["start"])
    assert all(starts[i, j].tolist() == [i, j] for i in range(2) for j in range(3))  # each from the seed there
    for name, tol in {"L": 2e-3, "vo_over_V": 1e-3}.items():  # the charts issue's continuation tolerances
        np.testing.assert_allclose(seeded.observables[name], chained.observables[name], rtol=tol)
    # L_p within 0.003ℓ but at (0.9, 0.03), the parachute's onset: there the slowest mode is so slow that
    # the chart's stop criterion ends each run before it settles, at an L_p that depends on the start
    # (measured, 13 nodes: chained 0.0000, from rest 0.0097, seeded 0.0181ℓ; all 0.0072ℓ at an area
    # tolerance of 1e-6 instead of 1e-4) — the start is not at fault, docs/charts.md
    onset = np.zeros((2, 3), dtype=bool)
    onset[1, 0] = True
    lp_gap = np.abs(seeded.observables["Lp"] - chained.observables["Lp"])
    assert lp_gap[~onset].max() < 0.003 and lp_gap[onset].max() < 0.025
    # where the seed has no steady state the case is not run
    holed = replace(paper, steady=paper.steady & ~np.eye(2, 3, 2, dtype=bool))
    spec = ChartSpec(law="nh", geometry="circular", nodes=13, size_ratios=(0.8, 0.9),
                     capillary_numbers=(0.03, 0.06, 0.09), prestress=0.04)
    results = build_chart(spec, tmp_path / "holed.h5", workers=1, seed=holed)
    assert results[0, 2].outcome == "skipped" and "seed chart" in results[0, 2].reason
    assert sum(r.steady for r in results.values()) == 5
    # the seed must share the mesh; a file with several candidates asks which
    with pytest.raises(ParameterError, match="another mesh"):
        build_chart(replace(spec, nodes=17), tmp_path / "x.h5", workers=1, seed=paper)
    with pytest.raises(ChartFileError, match="--seed-key"):
        find_seed(source, spec)
    with pytest.raises(ChartFileError, match="no chart 'nope'"):
        find_seed(source, spec, "nope")
    with pytest.raises(ChartFileError, match="no chart in .* is on the mesh"):
        find_seed(source, replace(spec, nodes=17))
    # a named seed on another mesh is refused before anything runs: a usage error, not a traceback
    result = CliRunner().invoke(app, [*ARGS[:-1], "0.02", "--nodes", "17", "--seed", str(source), "--seed-key",
                                      paper.key, "--out", str(tmp_path / "y.h5")], env={"COLUMNS": "200"})
    assert result.exit_code == 2 and "another mesh" in result.output and not (tmp_path / "y.h5").exists()


def test_a_square_charts_shapes_seed_a_rectangular_chart_stretched_across_the_section():
    """``chart build --geometry rectangular --seed SQUARE.h5``: the square chart's steady shapes carried
    into the W × h section of the same ℓ — depth x scaled by the ratio of the half-depths, width y by the
    half-widths' ratio — keep their volume and map the one section onto the other."""
    import math

    import capsulekit as ck
    from capsulekit.charts import ChartSpec, find_chart, shipped_charts
    from capsulekit.charts.sweep import seed_shapes, stretched_to_section

    ratio = 57.5 / 52
    sphere = ck.icosphere(3).points * 0.9
    moved = stretched_to_section(sphere, 1.0, ratio)
    assert np.ptp(moved[:, 0]) / np.ptp(sphere[:, 0]) == pytest.approx(1 / math.sqrt(ratio))  # half-depth 1/√r
    assert np.ptp(moved[:, 1]) / np.ptp(sphere[:, 1]) == pytest.approx(math.sqrt(ratio))  # half-width √r
    mesh = ck.icosphere(3)
    assert mesh.with_points(moved).volume == pytest.approx(mesh.with_points(sphere).volume, rel=1e-12)
    np.testing.assert_allclose(stretched_to_section(moved, ratio, 1.0), sphere, atol=1e-14)  # and back
    square = find_chart(shipped_charts(), law="nh", geometry="square", prestress=0.0)
    spec = ChartSpec(law="nh", geometry="rectangular", width_over_depth=ratio, size_ratios=(1.0,),
                     capillary_numbers=(0.03, 0.5))
    shapes = seed_shapes(spec, square)
    assert list(shapes) == [(0, 0)]  # Ca 0.5 is not on the square chart's grid
    i, j = np.argmin(np.abs(square.size_ratios - 1.0)), np.argmin(np.abs(square.capillary_numbers - 0.03))
    stored = np.asarray(square.data["shape"][i, j], dtype=float)
    np.testing.assert_allclose(shapes[0, 0], stretched_to_section(stored, 1.0, ratio))
    # in the rectangular channel the stretched capsule clears the nearer walls (x = ±h/2) as the square one did
    half_depth = 1 / math.sqrt(ratio)
    gap_square = 1 - np.abs(stored[:, 0]).max()
    assert half_depth - np.abs(shapes[0, 0][:, 0]).max() == pytest.approx(gap_square * half_depth, rel=1e-9)
    with pytest.raises(ParameterError, match="another mesh"):
        seed_shapes(ChartSpec(law="nh", geometry="circular", size_ratios=(1.0,), capillary_numbers=(0.03,)), square)


def test_the_square_and_rectangular_charts_are_one_family_in_w_over_h_and_the_inverse_reads_between_them():
    """The square chart is the W/h = 1 member of the rectangular charts' family: a channel of W/h between
    the shipped square (1) and 57.5 × 52 (1.106) charts gets the chart interpolated in W/h — linear with
    two members, each grid field the weighted sum — while a W/h within 2 % of a chart gets that chart and
    one beyond every chart is refused."""
    from capsulekit.charts import find_chart, shipped_charts
    from capsulekit.charts.family import section_chart

    charts = [c for c in shipped_charts() if c.geometry in ("square", "rectangular")]
    square = find_chart(charts, law="nh", geometry="square")
    rect = next(c for c in charts if c.geometry == "rectangular" and abs(c.attrs["width_over_depth"] - 57.5 / 52) < 1e-4)
    ratio = float(rect.attrs["width_over_depth"])
    assert chart_parameter(square, "width_over_depth") == 1.0 and chart_parameter(rect, "width_over_depth") == ratio
    assert [v for v, _ in family(charts, "width_over_depth", square)][:2] == [1.0, ratio]
    between = section_chart([square, rect], "nh", 1.05)
    assert between.geometry == "rectangular" and between.attrs["width_over_depth"] == 1.05
    w = (1.05 - 1.0) / (ratio - 1.0)
    both = square.steady & rect.steady
    np.testing.assert_array_equal(between.steady, both)
    for name in ("L", "Lp", "a_app", "vo_over_V"):
        np.testing.assert_allclose(between.observables[name][both],
                                   (1 - w) * square.observables[name][both] + w * rect.observables[name][both], rtol=1e-12)
    assert section_chart([square, rect], "nh", ratio) is rect and section_chart([square, rect], "nh", 1.0) is square
    assert section_chart([square, rect], "nh", 1.3) is None and section_chart([rect], "nh", 1.05) is None
    assert choose_chart([square, rect], "nh", "rectangular", 1.05).key == between.key
    assert choose_chart([square, rect], "nh", "rectangular", 1.1).key == rect.key  # within 2 % of 1.106
    with pytest.raises(MissingChartError, match="W/h 1.3"):
        choose_chart([square, rect], "nh", "rectangular", 1.3)
    with pytest.raises(ParameterError, match="circular channel has no width_over_depth"):
        chart_parameter(find_chart(shipped_charts(), law="nh", geometry="circular"), "width_over_depth")


def test_a_skalak_chart_seeded_by_the_neo_hookean_one_up_to_a_ca_continues_its_rows_beyond(charts, tmp_path):
    """``chart build --law sk --seed FILE --seed-up-to CA``: the cases of Ca ≤ CA start from the NH chart's
    shapes (the laws agree to first order in the strain), each row's larger Ca are a chain from its last
    case, and the chart lands on the one built along its rows from rest (the continuation tolerances)."""
    from capsulekit.charts import ChartSpec, build_chart

    paper = next(c for c in charts if chart_parameter(c, "prestress") == 0.0)
    spec = ChartSpec(law="sk", law_parameters={"shear_modulus": 1.0, "area_ratio": 1.0}, geometry="circular",
                     nodes=13, size_ratios=(0.8, 0.9), capillary_numbers=(0.03, 0.06, 0.09))
    seeded = build_chart(spec, tmp_path / "seeded.h5", workers=2, seed=paper, seed_up_to=0.03)
    chained = build_chart(spec, tmp_path / "chained.h5", workers=2)
    assert all(r.steady for r in seeded.values()) and all(r.steady for r in chained.values())
    for i in range(2):
        assert seeded[i, 0].start == (i, 0)  # from the NH chart's shape at its own point
        assert seeded[i, 1].start == (i, 0) and seeded[i, 2].start == (i, 1)  # then the row's chain
        assert chained[i, 0].start != (i, 0)
    for name, tol in {"L": 2e-3, "vo_over_V": 1e-3}.items():
        for ij, r in seeded.items():
            assert r.observables[name] == pytest.approx(chained[ij].observables[name], rel=tol), (name, ij)
    (chart,) = read_charts(tmp_path / "seeded.h5")
    assert chart.attrs["seed"] == paper.key and chart.attrs["seed_up_to"] == 0.03
    with pytest.raises(ParameterError, match="positive Ca"):
        build_chart(spec, tmp_path / "x.h5", workers=1, seed=paper, seed_up_to=0.0)
    with pytest.raises(ParameterError, match="needs a seed chart"):
        build_chart(spec, tmp_path / "x.h5", workers=1, seed_up_to=0.03)
    result = CliRunner().invoke(app, ["chart", "build", "--law", "sk", "--geometry", "circular", "--nodes", "13",
                                      "--size-ratios", "0.8", "--ca", "0.03", "--seed-up-to", "0.03",
                                      "--out", str(tmp_path / "y.h5")], env={"COLUMNS": "200"})
    assert result.exit_code == 2 and "--seed-up-to needs --seed" in result.output


def test_a_depth_offset_chart_holds_its_capsules_off_the_axis_in_3d_only():
    from capsulekit.charts import ChartSpec

    spec = ChartSpec(law="nh", size_ratios=(0.9,), capillary_numbers=(0.05,), depth_offset=0.08)
    sim = spec.simulation(0.9, 0.05)
    assert sim.offset == (0.08, 0.0) and sim.hold_offset
    assert spec.physics["depth_offset"] == 0.08
    centred = ChartSpec(law="nh", size_ratios=(0.9,), capillary_numbers=(0.05,))
    assert "depth_offset" not in centred.physics and not centred.simulation(0.9, 0.05).hold_offset  # keys unchanged
    with pytest.raises(ParameterError, match="3D solver"):
        ChartSpec(law="nh", geometry="circular", size_ratios=(0.9,), capillary_numbers=(0.05,), depth_offset=0.08)
    with pytest.raises(ParameterError, match="depth_offset"):
        ChartSpec(law="nh", size_ratios=(0.9,), capillary_numbers=(0.05,), depth_offset=-0.01)


def test_the_query_verb_reads_the_shipped_depth_offset_family_inside_its_domain_only():
    import json

    def query(*extra):
        return CliRunner().invoke(app, ["chart", "query", "--law", "nh", "--size-ratio", "0.9", "--ca", "0.06", *extra])

    centred, member, between = (json.loads(query(*x).output) for x in
                                ([], ["--depth-offset", "0.08"], ["--depth-offset", "0.04"]))
    assert between["chart"].endswith("@depth_offset=0.04")
    # at a grid point of the member: a quarter of its change in x² (0.04² / 0.08²)
    assert between["Lp"] == pytest.approx(centred["Lp"] + 0.25 * (member["Lp"] - centred["Lp"]), abs=1e-9)
    assert member["Lp"] > centred["Lp"] + 0.005  # the held capsule's parachute is deeper (docs/charts.md: +0.0094ℓ)
    outside = CliRunner().invoke(app, ["chart", "query", "--law", "nh", "--size-ratio", "1.1", "--ca", "0.06",
                                       "--depth-offset", "0.04"], env={"COLUMNS": "200"})
    assert outside.exit_code == 2 and "[0.85, 0.95]" in outside.output
