"""Paper-reproduction machinery: the run store resumes, Ca_max bracketing brackets, profiles compare."""

import json
from dataclasses import asdict, replace
from types import SimpleNamespace

import numpy as np
import pytest

import capsulekit as ck
from capsulekit.verification import crosscheck, paper, paper_figures
from capsulekit.verification.paper import bracket_ca_max, compare_profiles
from capsulekit.verification.runs import Case, Outcome, RunStore


def _fake_outcome(case, ca_max=0.1234):
    mesh = ck.icosphere(2, case.size_ratio)
    return Outcome(case, {"steady": case.capillary_number <= ca_max, "time": 1.0, "wall_time_s": 0.0,
                          "L": 2.0, "Lp": 0.0, "tip_stretch": 1.5}, mesh)


def test_bracketing_finds_a_bracket_of_the_asked_width_around_ca_max(monkeypatch):
    monkeypatch.setattr(RunStore, "get", lambda self, case, start=None: _fake_outcome(case))
    for guess in (0.02, 0.1, 0.5):
        lo, hi, runs = bracket_ca_max(1.0, "square", guess=guess, precision=0.05)
        assert lo <= 0.1234 < hi and (hi - lo) / lo <= 0.05
        assert all(o.case.law == "nh" and o.case.geometry == "square" for o in runs)


def test_run_store_keeps_and_reuses_finished_runs(tmp_path, monkeypatch):
    case = Case("sk", 0.8, 0.1, nodes=162)
    calls = []

    class Result:
        mesh = ck.icosphere(2, 0.8).scaled(1.01)
        run = SimpleNamespace(points=mesh.points, outcome="steady")

        def summary(self):
            return {"steady": True, "L": 1.7, "time": 2.0}

    monkeypatch.setattr(ck.Simulation, "run", lambda self, *a, **k: calls.append(1) or Result())
    first = RunStore(tmp_path).get(case)
    again = RunStore(tmp_path).get(case)
    assert len(calls) == 1 and again.summary == first.summary
    assert np.array_equal(again.mesh.points, Result.mesh.points)
    assert sorted(p.suffix for p in tmp_path.iterdir()) == [".json", ".npy"]
    RunStore(None).get(case)  # no folder: always runs
    assert len(calls) == 2


def test_profile_comparison_of_a_sphere_and_a_scaled_sphere():
    a = Outcome(Case("nh", 1.0, 0.1), {"L": 2.0, "Lp": 0.0}, ck.icosphere(4))
    b = Outcome(Case("sk", 1.0, 0.2), {"L": 2.2, "Lp": 0.0}, ck.icosphere(4, 1.1))
    rows = {r["quantity"].split(",")[0]: r["measured"] for r in compare_profiles("t", a, b)}
    assert rows["RMS profile distance/ℓ"] == pytest.approx(0.1, rel=1e-2)
    assert rows["L difference/ℓ"] == pytest.approx(-0.2)


def test_fig3_rows_judge_each_parachute_against_the_paper_and_bending_continues_the_bending_free_run(monkeypatch):
    depth = {("nh", 0.05, 0.0): 0.255, ("sk", 0.05, 0.0): 0.092, ("sk", 0.05, 0.01): 0.042}
    starts = []

    def get(self, case, start=None):
        starts.append((case, start))
        lp = depth.get((case.law, case.capillary_number, case.bending_modulus), 0.0)
        return Outcome(case, {"steady": True, "time": 1.0, "wall_time_s": 0.0, "L": 2.4, "Lp": lp},
                       ck.icosphere(2, case.size_ratio))

    monkeypatch.setattr(RunStore, "get", get)
    plain = {r["quantity"]: r for r in paper.fig3_profiles(nodes=162)}
    verdict = {q: (r["measured"], r["reference"]) for q, r in plain.items() if q.startswith("parachute")}
    assert verdict == {"parachute (1: L_p/ℓ > 0.05), NH at Ca=0.01": (0.0, 0.0),
                       "parachute (1: L_p/ℓ > 0.05), SK at Ca=0.01": (0.0, 0.0),
                       "parachute (1: L_p/ℓ > 0.05), NH at Ca=0.05": (1.0, 1.0),
                       "parachute (1: L_p/ℓ > 0.05), SK at Ca=0.05": (1.0, 0.0)}  # the bending-free disagreement
    assert all(start is None and case.bending_modulus == 0 for case, start in starts)
    starts.clear()
    bent = {r["quantity"]: r for r in paper.fig3_bending(nodes=162)}
    assert {r["case"] for r in bent.values()} == {"fig3-bending"}
    assert bent["parachute (1: L_p/ℓ > 0.05), SK at Ca=0.05, k_b=0.01"]["measured"] == 0.0
    continued = [(case, start) for case, start in starts if case.bending_modulus]
    assert len(continued) == 4 and all(start.case == replace(case, bending_modulus=0.0, speed_tolerance=0.02)
                                       and case.speed_tolerance == paper.BENDING_SPEED_TOLERANCE
                                       for case, start in continued)


def test_an_overlay_figure_of_two_runs_is_a_non_trivial_png(tmp_path, monkeypatch):
    monkeypatch.setenv("MESA_SHADER_CACHE_DIR", str(tmp_path))
    coarse = {"nodes": 162, "wall_element_size": 0.5, "wall_half_length": 2.0}
    first = Outcome(Case("nh", 0.8, 0.05, **coarse), {"steady": True, "time": 1.0},
                    ck.icosphere(2, 0.8).with_points(ck.icosphere(2, 0.8).points * [1, 1, 1.3]))
    second = Outcome(Case("sk", 0.8, 0.05, bending_modulus=0.01, **coarse), {"steady": False, "time": 2.0},
                     ck.icosphere(2, 0.8))
    path = paper_figures.overlay_figure(first, second, tmp_path / "pair.png")
    from PIL import Image

    image = np.asarray(Image.open(path).convert("RGB"))
    assert image.shape[0] > 200 and len(np.unique(image.reshape(-1, 3), axis=0)) > 10


def test_paper_figures_draw_the_stored_pairs_with_and_without_bending(tmp_path, monkeypatch):
    drawn = []
    monkeypatch.setattr(RunStore, "get", lambda self, case, start=None: Outcome(case, {"steady": True}, ck.icosphere(1)))
    monkeypatch.setattr(paper_figures, "overlay_figure", lambda a, b, path: drawn.append((a.case, b.case)) or path)
    stored = [Case(law, 1.1, 0.05) for law in ("nh", "sk")]
    stored += [paper.with_bending(c) for c in stored]
    stored.append(Case("nh", 1.1, 0.01))  # its SK partner is missing: no figure
    for case in stored:
        (tmp_path / f"{case.key}.json").write_text(json.dumps({"case": asdict(case), "steady": True}))
    written = paper_figures.paper_figures(tmp_path, tmp_path / "figures")
    assert [p.name for p in written if p.name.startswith("fig3")] == ["fig3_ca0.05.png", "fig3_ca0.05_kb0.01.png"]
    assert drawn == [tuple(stored[:2]), tuple(stored[2:4])]


def test_every_reproduction_case_is_registered():
    from capsulekit.verification import CASES

    for name, func in (("fig3-profiles", paper.fig3_profiles), ("fig3-bending", paper.fig3_bending),
                       ("fig3-high-ca", paper.fig3_high_ca),
                       ("ca-max", paper.ca_max), ("fig9-pairs", paper.fig9_pairs),
                       ("apparent-radius", paper.apparent_radius),
                       ("axisym-crosscheck", crosscheck.solver_crosscheck), ("tube-ca-max", crosscheck.tube_ca_max),
                       ("axisym-limits", crosscheck.axisymmetric_limits),
                       ("fixed-shape-crosscheck", crosscheck.fixed_shape_crosscheck),
                       ("axisym-crosscheck-extrapolated", crosscheck.extrapolated_crosscheck),
                       ("axisym-crosscheck-bending", crosscheck.bending_crosscheck)):
        assert CASES[name] is func


def test_axisymmetric_cases_are_stored_as_meridians_and_continue(tmp_path):
    store = RunStore(tmp_path)
    first = store.get(Case("nh", 0.7, 0.05, "circular", 17, solver="axisymmetric"))
    assert first.steady and first.points.shape == (17, 2) and first.case.key.endswith("-n17-axi-tf")
    assert first.summary["method"] == "axisymmetric" and first.summary["start"] is None
    again = store.get(first.case)
    assert np.array_equal(again.points, first.points) and again.summary == first.summary
    assert again.mesh.volume == pytest.approx(4 * np.pi * 0.7**3 / 3, rel=0.03)  # the revolved surface
    nxt = store.get(Case("nh", 0.7, 0.08, "circular", 17, solver="axisymmetric"), start=first)
    cold = RunStore(None).get(Case("nh", 0.7, 0.08, "circular", 17, solver="axisymmetric"))
    assert nxt.summary["start"] == first.case.key and nxt.steady
    assert nxt.summary["L"] == pytest.approx(cold.summary["L"], rel=2e-3)  # the same steady state, from rest
    assert nxt.summary["time"] < cold.summary["time"]  # reached sooner
    with pytest.raises(ck.ParameterError, match="same solver"):
        store.get(Case("nh", 0.7, 0.09, "circular", 33, solver="axisymmetric"), start=first)
    with pytest.raises(ck.ParameterError, match="unknown solver"):
        Case("nh", 0.7, 0.05, solver="2d")


def test_a_case_with_bending_has_its_own_key_and_passes_k_b_to_the_simulation():
    plain, bent = Case("nh", 1.1, 0.05, "circular"), Case("nh", 1.1, 0.05, "circular", bending_modulus=0.005)
    assert bent.key == plain.key + "-kb0.005" and bent.simulation().bending_modulus == 0.005
    axi = Case("nh", 1.1, 0.05, "circular", 65, solver="axisymmetric", relaxed=False, speed_tolerance=2e-3,
               bending_modulus=0.005)
    assert axi.key.endswith("-axi-carried-v0.002-kb0.005") and axi.simulation().bending_modulus == 0.005


def test_a_3d_continuation_starts_from_the_stored_surface(tmp_path, monkeypatch):
    starts = []

    class Result:
        mesh = ck.icosphere(2, 0.8)
        run = SimpleNamespace(points=mesh.points, outcome="steady")

        def summary(self):
            return {"steady": True, "L": 1.6, "time": 1.0}

    monkeypatch.setattr(ck.Simulation, "run", lambda self, *a, start=None, **k: starts.append(start) or Result())
    store = RunStore(tmp_path)
    first = store.get(Case("nh", 0.8, 0.05, "circular", 162))
    store.get(Case("nh", 0.8, 0.08, "circular", 162), start=first)
    assert starts[0] is None and isinstance(starts[1], ck.SurfaceMesh)
    assert np.array_equal(starts[1].points, first.mesh.points)


def test_a_3d_run_continues_on_the_next_mesh_level_from_the_subdivided_surface(tmp_path, monkeypatch):
    starts = []

    def run(self, *args, start=None, **kwargs):
        starts.append(start)
        mesh = start if start is not None else ck.icosphere(2, 1.1).with_points(ck.icosphere(2, 1.1).points * [1, 1, 1.3])
        return SimpleNamespace(run=SimpleNamespace(points=mesh.points, outcome="steady"), summary=lambda: {"steady": True, "time": 1.0})

    monkeypatch.setattr(ck.Simulation, "run", run)
    store = RunStore(tmp_path)
    coarse = store.get(Case("nh", 1.1, 0.1, "square", 162))
    fine = store.get(Case("nh", 1.1, 0.1, "square", 642), start=coarse)
    assert isinstance(starts[1], ck.SurfaceMesh) and starts[1].n_points == 642
    assert np.array_equal(starts[1].points, coarse.mesh.refined().points) and fine.summary["start"] == coarse.case.key
    assert np.array_equal(fine.mesh.points[:162], coarse.mesh.points)  # the coarse nodes kept, in order
    for wrong in (Case("nh", 1.1, 0.12, "square", 642), Case("nh", 1.1, 0.1, "square", 2562)):
        with pytest.raises(ck.ParameterError, match="one level coarser"):
            store.get(wrong, start=coarse)  # another Ca, or two levels up
    assert len(starts) == 2  # refused before running


def test_a_failed_run_is_stored_as_not_steady_with_its_reason_last_shape_and_length_history(tmp_path):
    """A 9-node meridian at Ca 2 folds within t ≈ 1 (0.3 s): the run ends ``diverged`` and the store keeps it
    as a failed run with its last accepted shape, not rerun."""
    case = Case("nh", 0.9, 2.0, "circular", 9, solver="axisymmetric")
    o = RunStore(tmp_path).get(case)
    assert not o.steady and o.summary["failed"] and o.summary["outcome"] == "diverged"
    assert o.summary["reason"].startswith("run failed: ") and "no longer resolved" in o.summary["reason"]
    assert paper.verdict(o) == "f" and o.points.shape == (9, 2) and o.summary["time"] > 0
    assert 0.0 < o.summary["length_history"][-1][0] <= o.summary["time"]
    assert RunStore(tmp_path).get(case).summary["reason"] == o.summary["reason"]  # kept, not rerun


def test_ca_max_brackets_the_square_in_3d_and_the_tube_axisymmetrically(monkeypatch):
    monkeypatch.setattr(RunStore, "get", lambda self, case, start=None: _fake_outcome(
        case, 0.1234 if case.geometry == "square" else 0.1111))
    rows = list(paper.ca_max(size_ratios=(1.0, 1.2), precision=0.05))
    by_name = {r["quantity"]: r for r in rows}
    for a, nodes in ((1.0, 2562), (1.2, 2562)):
        square, tube = by_name[f"Ca_max square at a/ℓ={a}, bracket midpoint"], by_name[f"Ca_max circular at a/ℓ={a}, bracket midpoint"]
        assert square["measured"] == pytest.approx(0.1234, rel=0.03) and f"{nodes} nodes, wall 0.1ℓ" in square["note"]
        assert tube["measured"] == pytest.approx(0.1111, rel=0.03) and "65 meridian nodes" in tube["note"]
        assert by_name[f"square minus circular Ca_max at a/ℓ={a}"]["measured"] == pytest.approx(0.0123, abs=0.006)


def test_the_ca_max_chart_is_drawn_from_the_stored_runs_of_each_bracket(tmp_path):
    from capsulekit.output.figures import save_figure

    runs = {"square": [(0.07, True), (0.105, False), (0.0744, True), (0.0788, False)],
            "circular": [(0.0667, True), (0.0683, False), (0.02, True)]}
    for geometry, cases in runs.items():
        template = paper.ca_max_case(1.1, geometry)
        for ca, steady in cases:
            key = Case(**{**template.__dict__, "capillary_number": ca}).key
            (tmp_path / f"{key}.json").write_text(
                json.dumps({"case": {"capillary_number": ca}, "steady": steady}))
    (tmp_path / "square-nh-a1.1000-ca0.09000-n642-h0.100-L3.json").write_text("{}")  # another resolution
    found = {g: paper_figures.stored_ca_max_runs(tmp_path, paper.ca_max_case(1.1, g)) for g in runs}
    unchecked = {g: sorted((ca, None if ok else False) for ca, ok in r) for g, r in runs.items()}
    assert found == unchecked  # no run one resolution finer is stored: steady ones are unchecked
    assert paper_figures.ca_max_bracket(found["square"]) == (0.0744, 0.0788)
    assert paper_figures.ca_max_bracket(found["circular"]) == (0.0667, 0.0683)
    assert paper_figures.ca_max_bracket([(0.05, True)]) is None
    # a resolved run is the lower end; unchecked ones above a held or unsteady run say nothing
    assert paper_figures.ca_max_bracket([(0.05, True), (0.07, None), (0.08, False), (0.09, None)]) == (0.05, 0.08)
    assert paper_figures.ca_max_bracket([(0.05, None), (0.1, False), (0.12, None), (0.15, False)]) == (0.05, 0.1)
    path = save_figure(paper_figures.ca_max_chart({g: {1.1: r} for g, r in found.items()}), tmp_path / "fig4.png")
    assert path.stat().st_size > 10_000


def test_the_tip_stretch_chart_reads_each_resolution_from_the_store(tmp_path):
    from capsulekit.axisym.meridian import sphere_nodes, uniform_theta
    from capsulekit.output.figures import save_figure

    for geometry, inflation in (("square", 1.2), ("circular", 1.5)):
        template = paper.ca_max_case(1.1, geometry)
        for case in (template, template.refined()):
            points = sphere_nodes(uniform_theta(case.nodes), 1.1 * inflation) if geometry == "circular" \
                else ck.icosphere(ck.icosphere_level(case.nodes), 1.1 * inflation).points
            c = replace(case, capillary_number=0.05)
            (tmp_path / f"{c.key}.json").write_text(json.dumps({"case": c.__dict__, "steady": True}))
            np.save(tmp_path / f"{c.key}.npy", points)
    series = paper_figures.tip_series(tmp_path, (1.1,))
    assert list(series[1.1]) == ["square, 2562 nodes", "square, 10242 nodes", "tube, 65 meridian nodes",
                                 "tube, 129 meridian nodes"]
    for label, points in series[1.1].items():  # an inflated sphere: the tip stretch is the inflation
        assert points == [(0.05, pytest.approx(1.2 if label.startswith("square") else 1.5, rel=1e-9), True)]
    for geometry in ("circular", "square"):  # each stored with its finer run, which keeps the tip stretch
        assert paper_figures.stored_ca_max_runs(tmp_path, paper.ca_max_case(1.1, geometry)) == [(0.05, True)]
    template = paper.ca_max_case(1.1, "square")
    for case, inflation in ((template, 1.2), (template.refined(), 1.5)):  # the finer tip stretches further
        c = replace(case, capillary_number=0.07)
        (tmp_path / f"{c.key}.json").write_text(json.dumps({"case": c.__dict__, "steady": True}))
        np.save(tmp_path / f"{c.key}.npy", ck.icosphere(ck.icosphere_level(c.nodes), 1.1 * inflation).points)
    assert paper_figures.stored_ca_max_runs(tmp_path, template) == [(0.05, True), (0.07, False)]  # held
    path = save_figure(paper_figures.tip_stretch_chart(series), tmp_path / "tip.png")
    assert path.stat().st_size > 10_000


def test_the_extrapolated_crosscheck_continues_each_case_on_two_walls_and_extrapolates_in_h2(monkeypatch):
    starts = {}

    def get(self, case, start=None):
        starts[case.key] = start
        h = case.wall_element_size if case.solver == "3d" and case.wall_half_length == 2.5 else 0.0
        value = 1.1 - 2.0 * h**2  # the 3D error of the fake is quadratic in the wall element size
        return Outcome(case, {"steady": True, "time": 1.0, "wall_time_s": 0.0, "L": 2 * value, "Lp": 0.0,
                              "vo_over_V": value}, ck.icosphere(1))

    monkeypatch.setattr(RunStore, "get", get)
    rows = list(crosscheck.extrapolated_crosscheck(laws=("nh",), size_ratios=(1.1,)))
    assert len(rows) == 9
    assert all(r["measured"] == pytest.approx(r["reference"], abs=1e-12) for r in rows)
    fine = Case("nh", 1.1, 0.03, "circular", 2562, 0.08, wall_half_length=2.5)
    assert starts[fine.key].case == Case("nh", 1.1, 0.03, "circular", 2562)  # continued from the default wall
    axi = Case("nh", 1.1, 0.03, "circular", 65, solver="axisymmetric", speed_tolerance=2e-3)
    assert axi.key in starts and axi.key.endswith("-axi-tf-v0.002")


def test_each_run_of_a_bracket_says_why_it_is_not_steady():
    def outcome(ca, steady, reason=""):
        return Outcome(Case("nh", 1.0, ca), {"steady": steady, "reason": reason, "tip_stretch": 2.0}, ck.icosphere(1))

    runs = [outcome(0.1, True), outcome(0.2, False, "no steady state: continuous elongation (L = 3.3 grew)"),
            outcome(0.15, False, "no steady state by t = 40 (length still growing: dL = 9e-2)"),
            outcome(0.125, False, "no steady state by t = 40 (area still varying: dL = -2.5e-3)"),
            outcome(0.3, False, "run failed: the capsule crossed the channel wall at t = 19.4")]
    assert paper.bracket_runs(runs) == "0.1s(λ 2), 0.2e, 0.15g, 0.125u, 0.3f"
    assert set(paper.VERDICTS) == {"s", "e", "g", "u", "f", "r"}


def _tip_outcome(case, tip, steady=True):
    return Outcome(case, {"steady": steady, "reason": "", "tip_stretch": tip, "wall_time_s": 1.0, "time": 9.0},
                   ck.icosphere(1))


def test_a_steady_state_whose_tip_stretch_moves_under_refinement_is_held_by_the_mesh():
    case = Case("nh", 1.1, 0.1, "circular", 65, solver="axisymmetric")
    assert case.refined().nodes == 129 and Case("nh", 1.1, 0.1).refined().nodes == 10242
    coarse = _tip_outcome(case, 2.82)
    for finer, letter in ((_tip_outcome(case.refined(), 2.81), "s"), (_tip_outcome(case.refined(), 3.69), "r"),
                          (_tip_outcome(case.refined(), 2.82, steady=False), "r")):
        assert paper.verdict(replace(coarse, refined=finer)) == letter
    assert paper.verdict(coarse) == "s"  # unchecked
    assert paper.bracket_runs([replace(coarse, refined=_tip_outcome(case.refined(), 3.69))]) == "0.1r(λ 2.82/3.69)"


def test_fig3b_counts_the_nh_state_whose_tip_runs_away_under_refinement_as_not_steady(monkeypatch):
    tips = {("sk", 2562): 1.17, ("sk", 10242): 1.17, ("nh", 2562): 6.33, ("nh", 10242): 12.1}  # measured
    monkeypatch.setattr(RunStore, "get", lambda self, case, start=None: _tip_outcome(case, tips[case.law, case.nodes]))
    rows = {r["quantity"].split()[0]: r for r in paper.fig3_high_ca(refine=True)}
    assert rows["SK"]["measured"] == rows["SK"]["reference"] == 1.0
    assert rows["NH"]["measured"] == rows["NH"]["reference"] == 0.0
    assert "10242 nodes: steady=True, tip stretch 12.1" in rows["NH"]["note"]
    monkeypatch.setattr(RunStore, "load", lambda self, case: None)
    unchecked = {r["quantity"].split()[0]: r for r in paper.fig3_high_ca()}
    assert unchecked["NH"]["measured"] == 1.0 and "not checked on 10242 nodes" in unchecked["NH"]["note"]


def test_a_refined_bracket_counts_only_resolved_steady_states(monkeypatch):
    """A fake NH tube: steady up to Ca 0.1234, but the tip stretch is the mesh's above Ca 0.1."""
    def get(self, case, start=None):
        held = case.capillary_number > 0.1
        tip = 1.5 * (case.nodes / 65 if held else 1.0)
        return _tip_outcome(case, tip, steady=case.capillary_number <= 0.1234)

    monkeypatch.setattr(RunStore, "get", get)
    lo, hi, runs = bracket_ca_max(1.0, "circular", nodes=65, guess=0.05, precision=0.05, solver="axisymmetric",
                                  refine=True)
    assert lo <= 0.1 < hi and (hi - lo) / lo <= 0.05
    assert {paper.verdict(o) for o in runs} >= {"s", "r"}
    assert all(o.refined is not None and o.refined.case == o.case.refined() for o in runs if o.steady)
    unrefined = bracket_ca_max(1.0, "circular", nodes=65, guess=0.05, precision=0.05, solver="axisymmetric")
    assert unrefined[0] <= 0.1234 < unrefined[1]


def test_an_axisymmetric_run_continues_on_the_finer_meridian(tmp_path):
    store = RunStore(tmp_path)
    coarse = store.get(Case("nh", 0.7, 0.05, "circular", 17, solver="axisymmetric"))
    fine = store.get(coarse.case.refined(), start=coarse)
    cold = RunStore(None).get(coarse.case.refined())
    assert fine.points.shape == (33, 2) and fine.summary["start"] == coarse.case.key and fine.steady
    assert fine.summary["L"] == pytest.approx(cold.summary["L"], rel=2e-3)  # the same steady state
    assert fine.summary["time"] < cold.summary["time"]  # reached sooner: the spline carried the shape
    assert paper.tip_converged(coarse, fine)  # a resolved tip: λ 1.0657 and 1.0632 (measured)
    legacy = replace(fine, summary={k: v for k, v in fine.summary.items() if k != "tip_stretch"})
    assert legacy.tip_stretch == pytest.approx(fine.summary["tip_stretch"], rel=1e-12)  # from the stored nodes
