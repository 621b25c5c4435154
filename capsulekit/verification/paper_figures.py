"""Figures of the paper-reproduction runs: NH/SK overlays (Fig. 3, 9), the Ca_max and tip-stretch charts
(Fig. 4), drawn from a :class:`~capsulekit.verification.runs.RunStore`."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from capsulekit.verification.paper import FIG3_BENDING_MODULUS, ca_max_case, tip_converged, with_bending
from capsulekit.verification.runs import Case, Outcome, RunStore


def overlay_figure(first: Outcome, second: Outcome, path: Path | str) -> Path:
    """The paper-style overlay of two stored runs (profile and xy section, walls drawn) as a PNG;
    both must be in the same channel with the same wall mesh."""
    from capsulekit.output.figures import profile_figure, save_figure
    from capsulekit.output.snapshot import take_snapshot

    wall = first.case.simulation().capsule_flow().wall  # both runs share the channel and its mesh

    def snapshot(o: Outcome):
        sim = o.case.simulation()
        return take_snapshot(sim.capsule_flow(wall), o.summary["time"], o.mesh, size_ratio=o.case.size_ratio,
                             initial_volume=sim.initial_mesh().volume)

    def label(o: Outcome) -> str:
        state = "" if o.steady else f", no steady state (last shape, tV/ℓ={o.summary['time']:.1f})"
        bending = f" k_b={o.case.bending_modulus:g}" if o.case.bending_modulus else ""
        return f"{o.case.law.upper()} Ca={o.case.capillary_number:g} a/ℓ={o.case.size_ratio:g}{bending}{state}"

    fig = profile_figure(snapshot(first), first.case.simulation().description(), label=label(first),
                         compare=[(label(second), snapshot(second))])
    return save_figure(fig, path)


def paper_figures(store: Path | str, folder: Path | str, *, nodes: int = 2562,
                  ca_max_sizes: tuple[float, ...] = (0.9, 1.0, 1.1, 1.2)) -> list[Path]:
    """Overlay PNGs of the stored Fig. 3 (and ``fig3-bending``) and Fig. 9 runs (only those already in
    ``store``), and the Ca_max chart of the stored brackets (:func:`ca_max_case`), into ``folder``;
    returns the files written."""
    from capsulekit.output.figures import save_figure

    runs, folder = RunStore(store), Path(folder)
    folder.mkdir(parents=True, exist_ok=True)

    def stored(case: Case) -> bool:
        return (Path(store) / f"{case.key}.json").exists()

    pairs = {f"fig3_ca{ca:g}": (Case("nh", 1.1, ca, nodes=nodes), Case("sk", 1.1, ca, nodes=nodes))
             for ca in (0.01, 0.05)}
    pairs.update({f"{name}_kb{FIG3_BENDING_MODULUS:g}": (with_bending(a), with_bending(b))
                  for name, (a, b) in list(pairs.items())})
    pairs["fig3b_ca0.1"] = (Case("sk", 1.1, 0.1, nodes=nodes), Case("nh", 1.1, 0.1, nodes=nodes))
    pairs["fig9a"] = (Case("nh", 0.90, 0.08, nodes=nodes), Case("sk", 0.90, 0.17, nodes=nodes))
    pairs["fig9b"] = (Case("nh", 1.10, 0.03, nodes=nodes), Case("sk", 1.09, 0.05, nodes=nodes))
    written = [overlay_figure(runs.get(a), runs.get(b), folder / f"{name}.png")
               for name, (a, b) in pairs.items() if stored(a) and stored(b)]
    brackets = {geometry: {a: stored_ca_max_runs(store, ca_max_case(a, geometry)) for a in ca_max_sizes}
                for geometry in ("square", "circular")}
    if any(runs for by_size in brackets.values() for runs in by_size.values()):
        written.append(save_figure(ca_max_chart(brackets), folder / "fig4_ca_max.png"))
        written.append(save_figure(tip_stretch_chart(tip_series(store, ca_max_sizes)), folder / "fig4_tip_stretch.png"))
    return written


def tip_series(store: Path | str, sizes: tuple[float, ...]) -> dict[float, dict[str, list[tuple[float, float, bool]]]]:
    """The stored front-tip stretches of the Fig. 4 brackets and of their cases one resolution finer,
    per a/ℓ and "channel, resolution" (:func:`tip_stretch_chart`)."""
    out: dict[float, dict[str, list[tuple[float, float, bool]]]] = {}
    for a in sizes:
        out[a] = {}
        for geometry, name in (("square", "square"), ("circular", "tube")):
            coarse = ca_max_case(a, geometry)
            unit = " meridian nodes" if coarse.solver == "axisymmetric" else " nodes"
            for case in (coarse, coarse.refined()):
                out[a][f"{name}, {case.nodes}{unit}"] = stored_tip_stretches(store, case)
    return out


def stored_ca_max_runs(store: Path | str, template: Case) -> list[tuple[float, bool | None]]:
    """(Ca, steady) of every stored run that differs from ``template`` only in Ca, sorted by Ca.
    steady is True for a steady run whose case one resolution finer is stored and keeps its tip
    stretch (:func:`tip_converged`), None for a steady run not so checked, False otherwise (no
    steady state, or one held by the mesh)."""
    runs, found = RunStore(store), []
    pattern = template.key.replace(f"-ca{template.capillary_number:.5f}-", "-ca*-")
    for path in Path(store).glob(f"{pattern}.json"):
        summary = json.loads(path.read_text())
        ca, state = summary["case"]["capillary_number"], None if summary["steady"] else False
        case = replace(template, capillary_number=ca)
        finer = runs.load(case.refined()) if summary["steady"] else None
        coarse = runs.load(case) if finer is not None else None
        if coarse is not None and finer is not None:
            state = tip_converged(coarse, finer)
        found.append((ca, state))
    return sorted(found)


def stored_tip_stretches(store: Path | str, template: Case) -> list[tuple[float, float, bool]]:
    """(Ca, front-tip stretch, steady) of every stored run that differs from ``template`` only in Ca
    (:attr:`Outcome.tip_stretch`), sorted by Ca; runs that failed before a step are left out."""
    runs, found = RunStore(store), []
    for ca, _ in stored_ca_max_runs(store, replace(template, nodes=template.nodes)):
        o = runs.load(replace(template, capillary_number=ca))
        if o is not None and not (o.summary.get("failed") and not o.summary.get("length_history")):
            found.append((ca, o.tip_stretch, o.steady))
    return found


def tip_stretch_chart(series: dict[float, dict[str, list[tuple[float, float, bool]]]]):
    """The NH front-tip stretch against Ca, one panel per a/ℓ, one line per channel and resolution
    (``series[a]["channel, resolution"]`` from :func:`stored_tip_stretches`, per channel the coarse
    resolution first: solid, the finer dashed; filled: steady). Below Ca_max the lines
    of one channel agree; where the tip is held by the mesh they part (Fig. 3b, Fig. 4)."""
    from matplotlib.figure import Figure

    sizes = sorted(series)
    fig = Figure(figsize=(3.2 * len(sizes), 3.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(sizes), sharey=True))
    for ax, a in zip(axes, sizes):
        seen: set[str] = set()
        for label, points in series[a].items():  # "channel, resolution": per channel the coarse one first
            channel = label.split(",")[0]
            marker, line = ("s", "--") if channel in seen else ("o", "-")
            seen.add(channel)
            if not points:
                continue
            colour = "C1" if channel == "tube" else "C0"
            ca, tip, _ = zip(*points)
            ax.plot(ca, tip, line, color=colour, alpha=0.6, label=label)
            for c, t, ok in points:
                ax.plot(c, t, marker, color=colour, markersize=4, markerfacecolor=colour if ok else "none")
        ax.set(xlabel=r"$Ca$", title=rf"$a/\ell = {a:g}$", yscale="log")
        ax.grid(True, which="both", alpha=0.3)
        if any(series[a].values()):
            ax.legend(fontsize="xx-small", loc="upper left")
    axes[0].set_ylabel(r"front-tip stretch $\lambda$ (filled: steady)")
    return fig


def ca_max_bracket(runs: list[tuple[float, bool | None]]) -> tuple[float, float] | None:
    """(largest steady Ca, smallest unsteady Ca above it) of (Ca, steady) runs (:func:`stored_ca_max_runs`);
    None without both. The lower end is the largest resolved steady run; without one, the largest
    unchecked steady run (None) below the smallest unsteady one: an unchecked run above a run held
    by the mesh or without steady state says nothing."""
    resolved = [ca for ca, ok in runs if ok is True]
    unsteady = [ca for ca, ok in runs if ok is False]
    if not resolved:
        resolved = [ca for ca, ok in runs if ok is None and (not unsteady or ca < min(unsteady))]
    above = [ca for ca in unsteady if resolved and ca > max(resolved)]
    return (max(resolved), min(above)) if above else None


def ca_max_chart(brackets: dict[str, dict[float, list[tuple[float, bool | None]]]]):
    """Paper Fig. 4: per channel and a/ℓ, the (Ca, steady) runs of :func:`stored_ca_max_runs` (filled:
    steady and resolved, half-filled: steady, not checked under refinement, open: no steady state or
    held by the mesh) and the Ca_max bracket they give (bar, hatched where its lower end is
    unchecked; midpoints joined across a/ℓ)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.0, 4.0), layout="constrained")
    ax = fig.subplots()
    names = {"square": "square (3D)", "circular": "tube of radius ℓ (axisymmetric)"}
    for i, (geometry, by_size) in enumerate(brackets.items()):
        colour, shift = f"C{i}", 0.006 * (2 * i - 1)  # side by side at each a/ℓ
        sizes, mids = [], []
        for a, runs in sorted(by_size.items()):
            for ca, ok in runs:
                ax.plot(a + shift, ca, "o", color=colour, markersize=3.5, markerfacecolor="none" if ok is False
                        else colour, fillstyle="left" if ok is None else "full")
            bracket = ca_max_bracket(runs)
            if bracket is not None:
                checked = dict(runs)[bracket[0]] is True
                ax.plot([a + shift] * 2, bracket, color=colour, linewidth=4, alpha=0.5 if checked else 0.25,
                        linestyle="-" if checked else (0, (1, 1)))
                sizes.append(a + shift)
                mids.append(0.5 * sum(bracket))
        ax.plot(sizes, mids, "-", color=colour, label=f"{names.get(geometry, geometry)}: Ca_max bracket")
    ax.set(xlabel=r"$a/\ell$", ylabel=r"$Ca$", title="NH: largest Ca with a steady state (paper Fig. 4)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", title="filled: steady, resolved; half: steady, unchecked; open: not",
              title_fontsize="x-small")
    return fig
