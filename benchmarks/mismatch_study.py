"""The blind mismatch study (issue 18, docs/mismatch.md): batches with an effect concealed, simulated finer
than the charts, rendered as recordings, measured and diagnosed without the answer, then scored.

Each batch of :data:`SPEC` is ``capsules`` capsules of one G_s at (a/ℓ, Ca) drawn at random inside the
shipped tube NH chart's domain (Ca between 0.01 and 0.9 Ca_max(a/ℓ)), each

1. **simulated** by the axisymmetric solver from rest at :data:`NODES` meridian nodes (the charts have
   33: no inverse crime) with the batch's physics (the law, prestress, K_s/G_s); the ``rectangular``
   batch (15 capsules inside the shipped square NH chart's domain) by the 3D solver in the paper's
   57.5 × 52 channel, each started from the square chart's interpolated shape stretched into that
   section and carried onto a finer mesh (:data:`NODES_3D`, 4002 nodes against the charts' 2562: no
   inverse crime) to a tighter steady criterion (:data:`AREA_TOLERANCE_3D`),
   and declared **square** of the width its walls show (:func:`declared`; ``rectangular-mean-side``: the
   same capsules declared square of side √(Wh), the paper's convention); ``null-square`` the same in
   the square channel, nothing concealed (the 3D chain's own false alarms); ``rectangular-25`` and
   ``null-square-25`` the same batches drawn to 25 capsules (their first 15 are the 15-capsule batches'
   runs, ``runs_of``: the same seed draws the same points first);
2. **rendered** as a recording of 40 frames with the default microscope (0.425 µm/px, 1 µm dark
   membrane band, Gaussian PSF of 1 px, camera noise of 3 grey levels, the tube's walls in view) and a
   flow rate unknown to the analysis, and **measured** by ``capsulekit measure``'s pipeline
   (:func:`capsulekit.recordings.measure_recording`) with the batch's edge setting (``outer`` conceals
   an edge offset: the band's outer edge instead of its mid-line);
3. **diagnosed** (:func:`capsulekit.diagnosis.diagnose`, base model NH, the charts given by ``--chart`` and
   the shipped ones) from the measured folder alone; the answers are kept in ``answers.json`` apart and
   read only by the scoring.

Scores: top-1 attribution over the effect batches (the verdict names the concealed hypothesis),
false alarms over the null batches (any verdict but ``consistent``), the concealed parameter against
its estimate, the corrected batch G_s against the truth. Every stage is cached under ``--work``
(rerun the same command to resume); the batches are regenerated from the seeds, never stored.

The ``off-centre`` batch (15 capsules) is simulated like ``null-square`` but each capsule held a depth x/ℓ
off the axis (:data:`OFFSETS`, along the line of sight: ``ChartSpec.depth_offset``), inside
:data:`OFFSET_DOMAIN` where it fits, and rendered by sections of its mesh about the channel's mid-plane
(the microscope's focus), off its own centre; its hypothesis reads the shipped offset member.
``null-offset-domain``: 15 centred capsules drawn the same way (offsets 0), the null of that domain.

The membrane batches' hypotheses read the shipped tube families (NH prestress α 0, 0.02, 0.05;
Evans–Skalak K_s/G_s 3 and 10), the rectangular one the shipped square and 57.5 × 52 NH charts;
``--chart`` adds others. A batch whose hypothesis has no chart is
diagnosed all the same (its hypothesis is "untested").

How long: about 15 s a tube capsule to simulate (a 3D one at 4002 nodes: 27–217 s, about twice the
2562-node run) and 6 s to render and measure, 20–45 s a batch to diagnose: some 45 minutes on the
2-core machine for the tube batches of the default SPEC (8 of 20; docs/mismatch.md has the runs), 20
minutes for each 25-capsule square batch with ``--workers 2`` (the 15-capsule ones are their first 15),
the off-centre batch some 2.5 hours (406–1556 s a held capsule at 4002 nodes, beside other runs), 5
minutes to re-diagnose the cached batches on the idle machine (12 beside other runs), and
``--calibrate 40`` another 45 minutes (both channels, beside other runs).

    python benchmarks/mismatch_study.py --work study --json mismatch.json [--workers 2] [--calibrate 40]

``--calibrate K`` then diagnoses K batches resampled from the null batches' capsules (:func:`calibrate`),
in each channel apart — the tube's 80 null capsules in batches of ``--capsules``, the square channel's
40 (``null-square-25`` and ``null-offset-domain``) in batches of 15: the false-alarm rate of the whole
chain (simulation finer than the charts, rendering, measurement).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import signal
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.stats import beta

from capsulekit.charts import ChartSpec, find_chart, shipped_charts
from capsulekit.charts.cases import run_case
from capsulekit.charts.sweep import executor_for, stretched_to_section
from capsulekit.diagnosis import diagnose
from capsulekit.diagnosis.inputs import read_batch
from capsulekit.geometry.shapes import sphere_of_nodes
from capsulekit.geometry.transfer import carried_onto
from capsulekit.inverse import load_charts
from capsulekit.inverse.measurements import Measurements
from capsulekit.recordings import (
    MeasureOptions,
    Recording,
    SteadyCapsule,
    measure_recording,
    render,
    resolve_metadata,
)
from capsulekit.recordings.synthetic import sidecar
from capsulekit.recordings.writer import write_tables

NODES = 49
"""Meridian nodes of the simulated capsules (the shipped tube charts have 33)."""

AREA_TOLERANCE_3D = 3e-5
"""Steady criterion of the 3D capsules (the charts': 1e-4)."""

NODES_3D = 4002
"""Capsule nodes of the 3D capsules: the geodesic sphere of frequency 20, 1.25 times finer in edge length
than the charts' 2562-node icosphere and a different mesh (the next icosphere, 10 242 nodes, costs some
20 times a run here; this one about twice). Their start is the square chart's shape carried onto it
(:func:`~capsulekit.geometry.transfer.carried_onto`); the wall is the charts' (0.1ℓ panels)."""

ELL_UM = 20.0
GS_N_M = 0.036
MU_PA_S = 0.05
PAPER_ASPECT = 57.5 / 52
"""W/h of the paper's channel: the ``rectangular`` batch's, declared square of the same width."""

OFFSETS = (0.04, 0.08)
"""The range of the ``off-centre`` batch's depth offsets x/ℓ (uniform): capsules held there, off the axis
along the line of sight; its truth is their mean square (x/ℓ)², the hypothesis's parameter."""

OFFSET_DOMAIN = ((0.85, 0.95), (0.04, 0.1))
"""(a/ℓ, Ca) ranges of the ``off-centre`` batch: where a capsule 0.08ℓ off the axis keeps a film of at
least 0.05ℓ to the wall on the square chart's shapes (half the wall's panel size), the offset member's grid."""

SPEC = [
    {"batch": "null-1", "seed": 11}, {"batch": "null-2", "seed": 12}, {"batch": "null-3", "seed": 13},
    {"batch": "null-4", "seed": 14},
    {"batch": "law", "seed": 21, "law": "sk", "law_parameters": {"area_ratio": 1.0}, "answer": "law-family"},
    {"batch": "prestress", "seed": 31, "prestress": 0.03, "answer": "prestress", "value": 0.03},
    {"batch": "area", "seed": 41, "law": "es", "law_parameters": {"dilatation_ratio": 10.0},
     "answer": "area-dilatation", "value": 7.0},
    {"batch": "edge", "seed": 51, "edge": "outer", "answer": "edge-offset"},
    {"batch": "rectangular", "seed": 61, "width_over_depth": PAPER_ASPECT, "answer": "aspect-ratio",
     "value": PAPER_ASPECT, "capsules": 15},
    {"batch": "rectangular-mean-side", "seed": 61, "width_over_depth": PAPER_ASPECT, "declared_side": "mean",
     "runs_of": "rectangular", "answer": "aspect-ratio", "value": PAPER_ASPECT, "capsules": 15},
    {"batch": "null-square", "seed": 71, "geometry": "square", "capsules": 15},
    {"batch": "rectangular-25", "seed": 61, "width_over_depth": PAPER_ASPECT, "runs_of": "rectangular",
     "answer": "aspect-ratio", "value": PAPER_ASPECT, "capsules": 25},
    {"batch": "null-square-25", "seed": 71, "geometry": "square", "runs_of": "null-square", "capsules": 25},
    {"batch": "off-centre", "seed": 81, "geometry": "square", "depth_offset": OFFSETS, "answer": "off-centre",
     "capsules": 15},
    {"batch": "null-offset-domain", "seed": 82, "geometry": "square", "depth_offset": (0.0, 0.0), "capsules": 15},
]


def geometry(batch: dict) -> str:
    """The channel a batch's capsules flow in: a tube unless it names a square or rectangular one."""
    return "rectangular" if "width_over_depth" in batch else batch.get("geometry", "circular")
"""The batches: a seed, the capsules' physics, the measurement's edge, and the answer (kept apart)."""


def draw(chart, batch: dict, count: int) -> list[tuple[float, ...]]:
    """The batch's capsules: (a/ℓ, Ca) inside ``chart``'s domain, Ca log-uniform from 0.01 to 0.9 Ca_max;
    an ``off-centre`` batch's inside :data:`OFFSET_DOMAIN`, each with its depth offset x/ℓ third."""
    rng = np.random.default_rng(batch["seed"])
    points: list[tuple[float, ...]] = []
    while len(points) < count:
        if "depth_offset" in batch:
            (a_low, a_high), (ca_low, ca_high) = OFFSET_DOMAIN
            a = float(rng.uniform(a_low, a_high))
            ca = float(math.exp(rng.uniform(math.log(ca_low), math.log(ca_high))))
            points.append((a, ca, float(rng.uniform(*batch["depth_offset"]))))
            continue
        a = float(rng.uniform(0.88, 1.15))
        low, high = chart.ca_bounds(a)
        points.append((a, float(math.exp(rng.uniform(math.log(max(low, 0.01)), math.log(0.9 * high))))))
    return points


@functools.cache
def square_chart():
    """The shipped square NH chart, read once per process (the 3D capsules start from its shapes)."""
    return find_chart(shipped_charts(), law="nh", geometry="square")


def simulate(batch: dict, a: float, ca: float, cache: Path, offset: float = 0.0) -> dict | None:
    """One capsule's steady profile and v_o/V (cached as JSON), and its nodes in 3D; ``offset``: held that
    far off the axis along the depth (x/ℓ)."""
    if cache.exists():
        return json.loads(cache.read_text()) or None
    if geometry(batch) != "circular":  # 3D, started from the square chart's shape carried into the section
        ratio = batch.get("width_over_depth", 1.0)
        spec = ChartSpec(law="nh", size_ratios=(a,), capillary_numbers=(ca,), geometry=geometry(batch),
                         width_over_depth=ratio, area_tolerance=AREA_TOLERANCE_3D, depth_offset=offset, nodes=NODES_3D)
        chart = square_chart()
        shape = carried_onto(sphere_of_nodes(int(chart.attrs["nodes"]), a), chart.shape(a, ca), sphere_of_nodes(NODES_3D, a))
        start = stretched_to_section(shape, 1.0, ratio)
        start[:, 0] += offset
        result = run_case(spec, (0, 0), start)
    else:
        spec = ChartSpec(law=batch.get("law", "nh"), size_ratios=(a,), capillary_numbers=(ca,), geometry="circular",
                         law_parameters=batch.get("law_parameters", {}), nodes=NODES, prestress=batch.get("prestress", 0.0))
        result = run_case(spec, (0, 0))
    out = {"profile": result.profile.tolist(), "vo_over_V": result.observables["vo_over_V"],
           "outcome": result.outcome, "wall_time_s": result.wall_time_s} if result.steady else {}
    if out and spec.solver == "3d":
        out["nodes"] = np.asarray(result.shape).tolist()
    cache.parent.mkdir(parents=True, exist_ok=True)
    cache.write_text(json.dumps(out))
    return out or None


def measured_batch(batch: dict, points: list, work: Path, workers: int = 1) -> tuple[Path, list[dict]]:
    """Simulate, render and measure every capsule of ``batch`` into ``work/<batch>/measured``."""
    folder = work / batch["batch"]
    stamp = folder / "spec.json"  # the cached runs and measurement are this batch's only
    nodes = NODES if geometry(batch) == "circular" else NODES_3D
    specification = json.dumps({"spec": batch, "nodes": nodes})
    if stamp.exists() and json.loads(stamp.read_text()) != json.loads(specification):  # as JSON: tuples are lists
        raise SystemExit(f"{folder} holds a batch of another specification: remove it or choose another --work")
    folder.mkdir(parents=True, exist_ok=True)
    stamp.write_text(specification)
    done = folder / "truths.json"
    if done.exists() and len(json.loads(done.read_text())["points"]) == len(points):
        return folder / "measured", json.loads(done.read_text())["truths"]
    runs = [work / batch.get("runs_of", batch["batch"]) / "runs" / f"{k:02d}.json" for k in range(len(points))]
    if workers > 1:  # the runs side by side first (each one thread); rendering and measuring follow in order
        with executor_for(workers) as pool:  # an interrupt or SIGTERM terminates the workers too
            list(pool.map(simulate, [batch] * len(points), [p[0] for p in points], [p[1] for p in points], runs,
                          [p[2] if len(p) > 2 else 0.0 for p in points]))
    truths = []
    rows, contours, summaries = [], {}, []
    options = MeasureOptions(edge=batch.get("edge", "membrane"))
    for k, (a, ca, *offset) in enumerate(points):
        state = simulate(batch, a, ca, runs[k], *offset)
        if state is None:
            continue
        capsule = steady_capsule(batch, state)
        velocity = GS_N_M * ca / MU_PA_S * 1e3  # V [mm/s] making G_s = μ V / Ca the batch's
        frames, truth = render(capsule, ell_um=ELL_UM, mean_velocity_mm_s=velocity, viscosity_Pa_s=MU_PA_S,
                               seed=1000 * batch["seed"] + k)
        m = measure_recording(Recording(frames=frames, source=Path(f"{batch['batch']}-{k}"), file_metadata={}),
                              resolve_metadata({}, declared(truth, batch.get("declared_side", "width"))), options=options)
        if not m.capsules:
            continue
        row = dict(m.capsules[0])
        row["capsule"] = f"{batch['batch']}-{k:02d}"
        rows.append(row)
        contours[row["capsule"]] = next(iter(m.contours.values()))
        summaries.append(m.summary)
        truths.append({"capsule": row["capsule"], "size_ratio": a, "ca": ca, **({"depth_offset": offset[0]} if offset else {})})
    merged = replace(m, capsules=rows, frames=[], contours=contours, outlines={}, summary=summaries[0])
    write_tables(merged, folder / "measured")  # one channel, one microscope: the first summary's walls stand
    done.write_text(json.dumps({"points": points, "truths": truths}))  # the batch is measured: rerun diagnoses only
    return folder / "measured", truths


def steady_capsule(batch: dict, state: dict) -> SteadyCapsule:
    """What the renderer draws: the tube's meridian, or the 3D capsule (sections off the mid-plane
    through the depth of field from its mesh)."""
    if "nodes" not in state:
        return SteadyCapsule(np.array(state["profile"]), state["vo_over_V"], "circular")
    nodes = np.array(state["nodes"])
    mesh = sphere_of_nodes(len(nodes)).with_points(nodes)
    return SteadyCapsule(np.array(state["profile"]), state["vo_over_V"], geometry(batch), batch.get("width_over_depth", 1.0),
                         mesh=mesh)


def declared(truth: dict, side: str = "width") -> dict:
    """The recording's metadata as the experimenter gives it: a rectangular channel is declared square, of
    the width its walls show (``side`` "width": the depth is taken to be the width), or of side √(Wh)
    ("mean": the paper's ℓ = √(Wh)/2 with square charts, so ℓ is right and the walls are √(W/h) farther
    apart than declared)."""
    meta = sidecar(truth)
    if meta["channel"] == "rectangular":
        mean = math.sqrt(meta["channel_width_um"] * meta["channel_depth_um"])
        width = meta["channel_width_um"] if side == "width" else mean
        meta.update(channel="square", channel_width_um=width, channel_depth_um=width)
    return meta


def _interrupted(signum, frame) -> None:
    raise KeyboardInterrupt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("mismatch-study"))
    parser.add_argument("--chart", type=Path, action="append", default=[])
    parser.add_argument("--capsules", type=int, default=20)
    parser.add_argument("--only", action="append", default=[], help="run only these batches")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--workers", type=int, default=1, help="processes simulating a batch's capsules")
    parser.add_argument("--calibrate", type=int, default=0, metavar="K",
                        help="then diagnose K batches resampled from the null batches' capsules (false alarms)")
    args = parser.parse_args()
    signal.signal(signal.SIGTERM, _interrupted)  # ends like Ctrl-C: the finished runs are cached, no orphan runs on
    nh = find_chart(shipped_charts(), law="nh", geometry="circular")
    square = find_chart(shipped_charts(), law="nh", geometry="square")
    charts = load_charts(args.chart)
    answers, verdicts = {}, {}
    for batch in SPEC:
        if args.only and batch["batch"] not in args.only:
            continue
        chart = nh if geometry(batch) == "circular" else square
        folder, truths = measured_batch(batch, draw(chart, batch, batch.get("capsules", args.capsules)), args.work,
                                        args.workers)
        value = batch.get("value")
        if "depth_offset" in batch:  # the truth of off-centre: the measured capsules' mean square offset
            value = float(np.mean([t["depth_offset"] ** 2 for t in truths]))
        answers[batch["batch"]] = {"answer": batch.get("answer"), "value": value, "truth": truths}
        table, known, _ = read_batch(folder)
        result = diagnose(table, "nh", charts=charts, measured=known)
        named = result.named
        after = result.population("after") or result.population("before")
        verdicts[batch["batch"]] = {
            "verdict": result.verdict.code, "named": result.verdict.hypothesis, "twin": result.verdict.twin,
            "words": result.verdict.words, "value": named.value if named else None,
            "low": named.low if named else None, "high": named.high if named else None,
            "Gs_before": result.population("before").Gs_N_m if result.population("before") else None,
            "Gs_after": after.Gs_N_m if after else None, "capsules": len(result.evidence)}
        print(batch["batch"], verdicts[batch["batch"]], flush=True)
    (args.work / "answers.json").write_text(json.dumps(answers, indent=1))
    report = score(answers, verdicts)
    if args.calibrate:  # per channel, each capsule once (a batch whose runs another batch extends is left out)
        report["calibration"] = {}
        extended = {b.get("runs_of") for b in SPEC if b["batch"] in answers}
        for channel, size in (("circular", args.capsules), ("square", SQUARE_CALIBRATION_SIZE)):
            nulls = [args.work / b["batch"] / "measured" for b in SPEC if not b.get("answer") and b["batch"] in answers
                     and geometry(b) == channel and b["batch"] not in extended]
            if nulls:
                report["calibration"][channel] = calibrate(nulls, charts, args.calibrate, size)
    print(json.dumps(report, indent=1))
    if args.json:
        args.json.write_text(json.dumps({"verdicts": verdicts, "score": report}, indent=1))


SQUARE_CALIBRATION_SIZE = 15
"""Capsules in a resampled square-channel null batch (the 3D effect batches' size)."""


def calibrate(folders: list[Path], charts: list, count: int, size: int, seed: int = 7) -> dict:
    """The false-alarm rate of ``count`` batches of ``size`` capsules drawn without replacement (within a
    batch) from the pooled capsules of the measured null ``folders`` — one channel and microscope, so
    the first folder's walls stand for all. The batches share capsules: their verdicts are not
    independent, and the interval (Clopper–Pearson, 95 %) is for the resampled population."""
    pool, known = [], {}
    for folder in folders:
        table, found, _ = read_batch(folder)
        pool += table.capsules
        known = known or found
    rng = np.random.default_rng(seed)
    verdicts = []
    for _ in range(count):
        pick = rng.choice(len(pool), size=min(size, len(pool)), replace=False)
        result = diagnose(Measurements([pool[i] for i in sorted(pick)]), "nh", charts=charts, measured=known)
        verdicts.append((result.verdict.code, result.verdict.hypothesis))
        print("calibration", len(verdicts), verdicts[-1], flush=True)
    alarms = sum(code != "consistent" for code, _ in verdicts)
    low = float(beta.ppf(0.025, alarms, count - alarms + 1)) if alarms else 0.0
    high = float(beta.ppf(0.975, alarms + 1, count - alarms)) if alarms < count else 1.0
    named: dict[str, int] = {}
    for code, name in verdicts:
        if code != "consistent":
            named[name or code] = named.get(name or code, 0) + 1
    return {"batches": count, "pool": len(pool), "size": size, "false_alarms": alarms / count,
            "interval": [low, high], "named": named}


def score(answers: dict, verdicts: dict) -> dict:
    """The study's scores (module docstring), from the answers read only now."""
    effects = [b for b, a in answers.items() if a["answer"]]
    nulls = [b for b, a in answers.items() if not a["answer"]]
    out: dict = {"effect_batches": len(effects), "null_batches": len(nulls)}
    out["top1"] = sum(verdicts[b]["named"] == answers[b]["answer"] for b in effects) / max(len(effects), 1)
    out["false_alarms"] = sum(verdicts[b]["verdict"] != "consistent" for b in nulls) / max(len(nulls), 1)
    out["per_batch"] = {}
    for b in effects:
        v, a = verdicts[b], answers[b]
        entry = {"answer": a["answer"], "named": v["named"], "verdict": v["verdict"]}
        if a["value"] is not None and v["value"] is not None and v["named"] == a["answer"]:
            entry.update(true=a["value"], estimate=v["value"], low=v["low"], high=v["high"])
        if v["Gs_after"]:
            entry["Gs_error_after"] = v["Gs_after"] / GS_N_M - 1
            entry["Gs_error_before"] = v["Gs_before"] / GS_N_M - 1
        out["per_batch"][b] = entry
    return out


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        raise SystemExit("interrupted: the finished runs are cached under --work; the same command resumes") from None
