"""What a capsule off-centre in depth shows a microscope focused on the channel's mid-plane, and the lift
that brings it back (the mismatch issue's `off-centre` hypothesis; docs/physics-effects.md).

A capsule a distance x off the axis along the depth h (the line of sight) is seen through the section
x = 0 of its shape, off its own mid-plane. Two things change what is measured: the section's geometry
(the same capsule cut off its centre — what the `focus` hypothesis models) and the capsule's own shape
and speed there (the local shear of the Poiseuille flow, the nearer wall). This separates them:

- NH, Ca ``--ca``, a/ℓ ``--sizes`` in the square channel, 642 nodes;
- centred (mirror-reduced wall), and held at each depth of ``--depths`` (``hold_offset``: the shape of a
  capsule passing there while it migrates; full wall), each to its steady criterion;
- for each held run: L, L_p, a_app of the section x = 0, v_o/V and the lateral velocity (the restoring
  lift, [V]); beside it the centred shape moved to x and cut by x = 0 (the section's geometry alone).

    python benchmarks/depth_offset.py --json depth_offset.json      # 2 + 6 runs, ~25 min on one core
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import capsulekit as ck
from capsulekit.observables import profile_observables

KEYS = ("L", "Lp", "a_app", "perimeter")


def run(a: float, ca: float, x: float, nodes: int) -> tuple[dict, object]:
    t0 = time.perf_counter()
    sim = ck.Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=a, capillary_number=ca,
                        nodes=nodes, **({"offset": (x, 0.0), "hold_offset": True} if x else {}))
    result = sim.run()
    s = result.summary()
    row = {"size_ratio": a, "ca": ca, "x": x, "outcome": s["outcome"], "time": s["time"],
           **{k: s[k] for k in KEYS}, "vo_over_V": s["vo_over_V"],
           "lateral_x": s.get("migration_x", 0.0) if x else 0.0, "seconds": time.perf_counter() - t0}
    return row, result.mesh


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", default="0.7,0.9")
    parser.add_argument("--depths", default="0.05,0.1,0.15")
    parser.add_argument("--ca", type=float, default=0.05)
    parser.add_argument("--nodes", type=int, default=642)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    rows = []
    for a in (float(v) for v in args.sizes.split(",")):
        centred, mesh = run(a, args.ca, 0.0, args.nodes)
        rows.append(centred)
        print(json.dumps(centred), flush=True)
        for x in (float(v) for v in args.depths.split(",")):
            row, _ = run(a, args.ca, x, args.nodes)
            moved = mesh.with_points(mesh.points + [x, 0.0, 0.0])
            section = profile_observables(moved, radius=a, off_axis=True).as_dict()
            row["section_only"] = {k: section[k] for k in KEYS}
            row["change"] = {k: row[k] / centred[k] - 1 if k != "Lp" else row[k] - centred[k] for k in KEYS}
            row["change"]["vo_over_V"] = row["vo_over_V"] / centred["vo_over_V"] - 1
            row["section_change"] = {k: section[k] / centred[k] - 1 if k != "Lp" else section[k] - centred[k]
                                     for k in KEYS}
            rows.append(row)
            print(json.dumps(row), flush=True)
            if args.json:
                args.json.write_text(json.dumps({"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                                                 "nodes": args.nodes, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
