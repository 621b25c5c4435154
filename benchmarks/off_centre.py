"""Off-centre capsules (channel-physics issue, "Off-centre"): a rigid-like capsule off the axis of a tube
against the small-sphere limit, and the lateral migration of deformable capsules in the square channel.

1. Tube of radius R = ℓ, NH capsule a/R = 0.2 at Ca = 0.01 (deformation below 1 %: rigid-like), started
   at b/R = 0, 0.2, 0.4, 0.6 off the axis, run until its shape settles (the default criteria of an
   off-centre run), at 642 nodes (and 162 for the resolution): its axial velocity v_o/V against
   Faxén's law for a force-free sphere in the Poiseuille flow u = 2V(1 − r²/R²),
   U = u(b) + (a²/6)∇²u = 2V(1 − b²/R²) − (4/3)V(a/R)² (Happel & Brenner 1965, §3-2), which neglects
   the wall's reflections: exact on the axis up to O((a/R)⁵) (Haberman & Sayre 1958: 1.94668 at
   a/R = 0.2), and increasingly too fast as the sphere nears the wall (the hindrance of Goldman, Cox &
   Brenner 1967). A rigid sphere does not migrate in Stokes flow (reversibility): the capsule's lateral
   velocity must be small.
2. Square channel, NH a/ℓ = 0.5 started at y = 0.4ℓ (in the image plane) at Ca = 0.05 and 0.2 (642
   nodes, full wall): the direction and rate of the lateral migration over 4 ℓ/V.

    python benchmarks/off_centre.py --json off_centre.json     # ~15 min on 2 idle cores
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import capsulekit as ck


def faxen(b: float, a: float) -> float:
    """Faxén's velocity of a force-free sphere of radius a at b off the axis of Poiseuille flow (R = V = 1)."""
    return 2.0 * (1.0 - b**2) - 4.0 / 3.0 * a**2


def run(flow, a: float, ca: float, offset: tuple[float, float], nodes: int, max_time: float) -> dict:
    t0 = time.perf_counter()
    sim = ck.Simulation(law=ck.get_law("nh"), flow=flow, size_ratio=a, capillary_number=ca, nodes=nodes,
                        offset=offset, criteria=ck.StopCriteria(max_time=max_time, speed_tolerance=None))
    result = sim.run()
    s = result.summary()
    h = result.run.history
    return {"outcome": s["outcome"], "vo_over_V": s["vo_over_V"], "offset_x": s["offset_x"], "offset_y": s["offset_y"],
            "migration_x": s["migration_x"], "migration_y": s["migration_y"], "time": s["time"],
            "evaluations": s["velocity_evaluations"], "seconds": time.perf_counter() - t0,
            "history": {"t": list(np.round(h.time, 4)), "x": list(np.round(h.centroid_x, 6)),
                        "y": list(np.round(h.centroid_y, 6))}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--skip-square", action="store_true")
    args = parser.parse_args()
    out: dict = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "tube": [], "square": []}
    for nodes, offsets in ((642, (0.0, 0.2, 0.4, 0.6)), (162, (0.4,))):
        for b in offsets:
            r = run(ck.CircularChannel(), 0.2, 0.01, (b, 0.0), nodes, 3.0)
            r.update(b=b, nodes=nodes, faxen=faxen(b, 0.2), error_percent=100 * (r["vo_over_V"] / faxen(b, 0.2) - 1))
            r.pop("history")
            out["tube"].append(r)
            print(f"tube b/R {b}: v_o/V {r['vo_over_V']:.5f}, Faxén {r['faxen']:.5f} ({r['error_percent']:+.2f} %), "
                  f"lateral {r['migration_x']:+.2e} V, {nodes} nodes, {r['outcome']} in {r['seconds']:.0f} s", flush=True)
    if not args.skip_square:
        for ca in (0.05, 0.2):
            r = run(ck.SquareChannel(), 0.5, ca, (0.0, 0.4), 642, 4.0)
            r.update(ca=ca)
            out["square"].append(r)
            print(f"square Ca {ca}: y {0.4} → {r['offset_y']:.4f} over {r['time']:.2f} ℓ/V, migration_y "
                  f"{r['migration_y']:+.4f} V (last unit of time), v_o/V {r['vo_over_V']:.4f}, {r['seconds']:.0f} s", flush=True)
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
