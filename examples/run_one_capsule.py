"""One neo-Hookean capsule in a square channel, run to its steady shape, with every output.

What it shows
    The basic use of capsulekit: a capsule whose stress-free sphere has radius a = 1.05 ℓ (ℓ the
    channel half-side) is carried by Poiseuille flow at Ca = μV/G_s = 0.05 until its shape is
    steady (paper §II, the area and node-speed criteria of ``StopCriteria``). A sphere that large
    does not fit in the channel, so the run starts from the same-volume spheroid inside it. The
    run feeds three outputs:

    - ``vtk/capsule.pvd``: a ParaView time series of the membrane (stretches, tensions, buckling
      map, load), with ``vtk/channel.vtp`` the channel boundary;
    - ``capsule.rrd``: a rerun recording of the same (open it with ``rerun capsule.rrd``);
    - ``figures/``: the steady profile after paper Fig. 3 (``profile.png``), the time histories of
      L, L_p, v_o, area and volume (``history.png``), a 3-D render coloured by the isotropic tension
      (``tension_3d.png``) and the mid-plane profile over time (``profile.gif``).

    It prints the steady observables: length L/ℓ, parachute depth L_p/ℓ, capsule velocity v_o/V,
    additional pressure drop ΔP ℓ/(μV), and whether and why the run stopped.

How long
    About 3–6 minutes at the defaults (2562 nodes, 0.1ℓ wall) on a 2-core machine — estimated,
    not measured: the 2562-node square-channel runs of docs/validation.md took 285–345 s on a
    machine shared with another run, plus the snapshots (one velocity evaluation and three files
    every 0.25 ℓ/V). The first run in a new channel also factors the wall matrix (about 3 minutes;
    cached, 2.4 GB, under ~/.cache/capsulekit). ``--nodes 642`` takes 1–2 minutes.

How to run
    python examples/run_one_capsule.py --out one-capsule
    python examples/run_one_capsule.py --out one-capsule --nodes 642 --size-ratio 0.9 --ca 0.1
"""

from __future__ import annotations

import argparse
from pathlib import Path

import capsulekit as ck
from capsulekit.output import FigureSet, RerunRecording, VTKSeries

VTK_FOLDER = "vtk"
RECORDING = "capsule.rrd"
FIGURES = "figures"


def run(out: Path, *, nodes: int = 2562, max_time: float = 40.0, size_ratio: float = 1.05,
        capillary_number: float = 0.05, save_interval: float = 0.25, **options) -> dict:
    """Run one NH capsule in the square channel into ``out``; return the run's summary.

    Parameters
    ----------
    out
        Output folder (created): ``vtk/``, ``capsule.rrd`` and ``figures/``.
    nodes
        Capsule mesh nodes (162, 642, 2562, 10242).
    max_time
        Stop here [ℓ/V] if no steady state is reached before.
    size_ratio, capillary_number
        a/ℓ and Ca = μV/G_s.
    save_interval
        Time between snapshots [ℓ/V].
    **options
        Further :class:`capsulekit.Simulation` options (``wall_element_size``,
        ``wall_half_length``, ``cache_dir``, ``solver``).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sim = ck.Simulation(law=ck.NeoHookean(), flow=ck.SquareChannel(), size_ratio=size_ratio,
                        capillary_number=capillary_number, nodes=nodes,
                        criteria=ck.StopCriteria(max_time=max_time), **options)
    outputs = [VTKSeries(out / VTK_FOLDER), RerunRecording(out / RECORDING), FigureSet(out / FIGURES)]
    return sim.run(outputs=outputs, save_interval=save_interval).summary()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("one-capsule"))
    parser.add_argument("--nodes", type=int, default=2562)
    parser.add_argument("--size-ratio", type=float, default=1.05, help="a/ℓ")
    parser.add_argument("--ca", type=float, default=0.05, help="capillary number μV/G_s")
    parser.add_argument("--max-time", type=float, default=40.0, help="stop here [ℓ/V]")
    parser.add_argument("--save-interval", type=float, default=0.25, help="time between snapshots [ℓ/V]")
    args = parser.parse_args()
    s = run(args.out, nodes=args.nodes, max_time=args.max_time, size_ratio=args.size_ratio,
            capillary_number=args.ca, save_interval=args.save_interval)
    print(f"NH capsule, square channel, a/ℓ = {args.size_ratio:g}, Ca = {args.ca:g}, {args.nodes} nodes")
    print(f"  L/ℓ   = {s['L']:.4f}     (length)")
    print(f"  L_p/ℓ = {s['Lp']:.4f}     (parachute depth; 0 for a convex rear)")
    print(f"  v_o/V = {s['vo_over_V']:.4f}     (capsule velocity over the mean flow velocity)")
    print(f"  ΔP    = {s['delta_p']:.3f}     (additional pressure drop, over μV/ℓ)")
    print(f"  steady: {s['steady']} at tV/ℓ = {s['time']:.2f} ({s['steps']} steps, {s['wall_time_s']:.0f} s)")
    print(f"  {s['reason']}")
    print(f"wrote {args.out / VTK_FOLDER / 'capsule.pvd'} (ParaView; channel: "
          f"{args.out / VTK_FOLDER / 'channel.vtp'})")
    print(f"      {args.out / RECORDING} (open with: rerun {args.out / RECORDING})")
    print(f"      {args.out / FIGURES}/ profile.png, history.png, tension_3d.png, profile.gif")


if __name__ == "__main__":
    main()
