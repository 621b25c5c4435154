"""Neo-Hookean against Skalak (C = 1): the same capsule, flow and Ca, two membrane laws.

What it shows
    Paper Fig. 3: in a square channel at a/ℓ = 1.1 and Ca = 0.05, the strain-softening neo-Hookean
    membrane (NH, w = (G_s/2)(I1 − 1 + 1/(I2 + 1))) already has a parachute rear, while the
    strain-hardening Skalak membrane with C = 1 (SK, w = (G_s/4)(I1² + 2 I1 − 2 I2 + C I2²)), which
    has the same small-strain moduli (G_s, K_s = 3 G_s), is still a slug with a convex rear. The
    two laws differ only at large strain, and a capsule this confined is strongly strained.

    Both runs go to their steady state; the example overlays their mid-plane profiles and
    widest cross-sections in ``profiles_nh_sk.png`` (``capsulekit.output.profile_figure`` with
    ``compare=``) and prints L/ℓ, L_p/ℓ and v_o/V for both. A rear counts as a parachute when
    L_p/ℓ > 0.05 (docs/validation.md: at 2562 nodes NH gives L/ℓ = 2.514, L_p/ℓ = 0.262,
    v_o/V = 1.056 here).

How long
    About 6–12 minutes at the defaults (two 2562-node runs, 0.1ℓ wall) on a 2-core machine —
    estimated from the same runs in docs/validation.md (NH 344 s, SK 307 s on a shared machine);
    the wall matrix is factored once (about 3 minutes, cached). ``--nodes 642`` takes a few
    minutes, with L_p about 10 % off.

How to run
    python examples/compare_nh_sk.py --out nh-vs-sk
"""

from __future__ import annotations

import argparse
from pathlib import Path

import capsulekit as ck
from capsulekit.output import profile_figure, save_figure

SIZE_RATIO = 1.1  # a/ℓ
CAPILLARY_NUMBER = 0.05
PARACHUTE = 0.05  # L_p/ℓ above which the rear counts as a parachute
FIGURE = "profiles_nh_sk.png"
LABELS = {"nh": "NH", "sk": "SK (C = 1)"}


def run(out: Path, *, nodes: int = 2562, max_time: float = 40.0, **options) -> dict[str, dict]:
    """Run the NH and the SK (C = 1) capsule; write the profile overlay into ``out``.

    Parameters
    ----------
    out
        Output folder (created), for ``profiles_nh_sk.png``.
    nodes
        Capsule mesh nodes (162, 642, 2562, 10242).
    max_time
        Stop each run here [ℓ/V] if no steady state is reached before.
    **options
        Further :class:`capsulekit.Simulation` options (``wall_element_size``,
        ``wall_half_length``, ``cache_dir``, ``solver``).

    Returns
    -------
    dict
        ``{"nh": summary, "sk": summary}``, each as :meth:`capsulekit.SimulationResult.summary`.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    laws = {"nh": ck.NeoHookean(), "sk": ck.Skalak(area_ratio=1.0)}
    summaries, snapshots, descriptions = {}, {}, {}
    for key, law in laws.items():
        sim = ck.Simulation(law=law, flow=ck.SquareChannel(), size_ratio=SIZE_RATIO,
                            capillary_number=CAPILLARY_NUMBER, nodes=nodes,
                            criteria=ck.StopCriteria(max_time=max_time), **options)
        result = sim.run()
        summaries[key] = result.summary()
        descriptions[key] = sim.description()
        snapshots[key] = result.snapshot()
    fig = profile_figure(snapshots["nh"], descriptions["nh"], label=LABELS["nh"],
                         compare=[(LABELS["sk"], snapshots["sk"])])
    nh, sk = summaries["nh"], summaries["sk"]
    fig.suptitle(f"square channel, a/ℓ = {SIZE_RATIO:g}, Ca = {CAPILLARY_NUMBER:g}, {nodes} nodes\n"
                 f"NH: L/ℓ = {nh['L']:.3f}, L_p/ℓ = {nh['Lp']:.3f};  SK: L/ℓ = {sk['L']:.3f}, L_p/ℓ = {sk['Lp']:.3f}")
    save_figure(fig, out / FIGURE)
    return summaries


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("nh-vs-sk"))
    parser.add_argument("--nodes", type=int, default=2562)
    parser.add_argument("--max-time", type=float, default=40.0, help="stop each run here [ℓ/V]")
    args = parser.parse_args()
    results = run(args.out, nodes=args.nodes, max_time=args.max_time)
    print(f"square channel, a/ℓ = {SIZE_RATIO:g}, Ca = {CAPILLARY_NUMBER:g}, {args.nodes} nodes")
    print(f"{'law':12s} {'L/ℓ':>8s} {'L_p/ℓ':>8s} {'v_o/V':>8s}  {'rear':10s} {'steady at tV/ℓ':>15s}")
    for key, s in results.items():
        rear = "parachute" if s["Lp"] > PARACHUTE else "convex"
        steady = f"{s['time']:.2f}" if s["steady"] else "not steady"
        print(f"{LABELS[key]:12s} {s['L']:8.4f} {s['Lp']:8.4f} {s['vo_over_V']:8.4f}  {rear:10s} {steady:>15s}")
    print(f"wrote {args.out / FIGURE}")


if __name__ == "__main__":
    main()
