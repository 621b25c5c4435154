"""A movie of a capsule taking its steady shape: a GIF of the mid-plane profile and a rerun recording.

What it shows
    A neo-Hookean capsule (a/ℓ = 0.9, Ca = 0.1) starts as the stress-free sphere on the axis of a
    square channel and is deformed by the Poiseuille flow until its shape is steady: the front
    stretches into a bullet and the rear flattens, then turns concave (a parachute). Every
    ``save_interval`` of run time the run hands a snapshot to its outputs
    (``capsulekit.output``):

    - a :class:`~capsulekit.output.RerunRecording`, ``capsule.rrd``: the 3-D membrane coloured by
      the isotropic tension and by the buckling map, the mid-plane profile and every observable
      as a time series. Open it with ``rerun capsule.rrd`` (``pip install rerun-sdk`` gives the
      viewer) and scrub the ``time`` timeline;
    - a small sink written here, :class:`Frames`, that keeps the snapshots (a sink is any object
      with ``start``, ``write`` and ``close``); after the run they become ``capsule.gif`` with
      :func:`capsulekit.output.animate`, one frame per snapshot, channel walls drawn.

    A smaller ``--save-interval`` gives a smoother movie; each snapshot costs one velocity
    evaluation.
    Snapshots are at least ``save_interval`` apart: once the solver's time step outgrows the
    interval, one is saved per step.

How long
    About 1–2 minutes at the defaults (642 nodes, 0.1ℓ wall, snapshots every 0.1 ℓ/V or more up
    to the steady state, reached at tV/ℓ ≈ 3) — estimated: measured once at 40 s on the earlier
    0.2ℓ default wall; the 642-node runs on the 0.1ℓ wall take 2–2.5× longer (docs/validation.md).
    The first run factors the channel wall matrix (about 3 minutes; cached, 2.4 GB).

How to run
    python examples/make_movie.py --out movie
    rerun movie/capsule.rrd
"""

from __future__ import annotations

import argparse
from pathlib import Path

import capsulekit as ck
from capsulekit.geometry.mesh import SurfaceMesh
from capsulekit.output import RerunRecording, Snapshot, animate

SIZE_RATIO = 0.9  # a/ℓ: still fits in the channel as a sphere
CAPILLARY_NUMBER = 0.1
GIF = "capsule.gif"
RECORDING = "capsule.rrd"


class Frames:
    """A snapshot sink that keeps every snapshot (with the run's description and channel)."""

    def __init__(self) -> None:
        self.snapshots: list[Snapshot] = []
        self.description: dict = {}
        self.boundary: SurfaceMesh | None = None

    def start(self, description: dict, boundary: SurfaceMesh | None) -> None:
        self.description, self.boundary = description, boundary

    def write(self, snapshot: Snapshot) -> None:
        self.snapshots.append(snapshot)

    def close(self, outcome: str | None = None) -> None:
        pass


def run(out: Path, *, nodes: int = 642, max_time: float = 10.0, save_interval: float = 0.1,
        fps: int = 10, **options) -> dict:
    """Run the capsule from the sphere, recording it; write ``capsule.gif`` and ``capsule.rrd``.

    Parameters
    ----------
    out
        Output folder (created).
    nodes
        Capsule mesh nodes (162, 642, 2562, 10242).
    max_time
        Stop here [ℓ/V] if no steady state is reached before.
    save_interval
        Time between snapshots (movie frames) [ℓ/V].
    fps
        Frames per second of the GIF.
    **options
        Further :class:`capsulekit.Simulation` options (``wall_element_size``,
        ``wall_half_length``, ``cache_dir``, ``solver``).

    Returns
    -------
    dict
        ``gif`` and ``rrd`` (paths), ``frames`` (snapshots saved, the start and final states
        included), ``time`` (last frame's time) and ``steady``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sim = ck.Simulation(law=ck.NeoHookean(), flow=ck.SquareChannel(), size_ratio=SIZE_RATIO,
                        capillary_number=CAPILLARY_NUMBER, nodes=nodes,
                        criteria=ck.StopCriteria(max_time=max_time), **options)
    frames = Frames()
    result = sim.run(outputs=[RerunRecording(out / RECORDING), frames], save_interval=save_interval)
    gif = animate(frames.snapshots, out / GIF, fps=fps, description=frames.description,
                  boundary=frames.boundary)
    return {"gif": gif, "rrd": out / RECORDING, "frames": len(frames.snapshots),
            "time": frames.snapshots[-1].time, "steady": result.run.steady}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("movie"))
    parser.add_argument("--nodes", type=int, default=642)
    parser.add_argument("--max-time", type=float, default=10.0, help="stop here [ℓ/V]")
    parser.add_argument("--save-interval", type=float, default=0.1, help="time between frames [ℓ/V]")
    parser.add_argument("--fps", type=int, default=10, help="GIF frames per second")
    args = parser.parse_args()
    r = run(args.out, nodes=args.nodes, max_time=args.max_time, save_interval=args.save_interval, fps=args.fps)
    state = "steady" if r["steady"] else "not yet steady"
    print(f"NH capsule, square channel, a/ℓ = {SIZE_RATIO:g}, Ca = {CAPILLARY_NUMBER:g}, {args.nodes} nodes: "
          f"{r['frames']} frames up to tV/ℓ = {r['time']:.2f} ({state})")
    print(f"wrote {r['gif']} (mid-plane profile, {args.fps} frames per second)")
    print(f"      {r['rrd']} (3-D membrane, tensions, buckling, observables); open it with: rerun {r['rrd']}")


if __name__ == "__main__":
    main()
