"""One steady state on the full wall and on the mirror-reduced wall, in one process.

What it measures
    The default case of ``capsulekit simulate`` (NH, a/ℓ 1.05, Ca 0.05, 2562 nodes, the 0.1ℓ wall,
    from rest to the steady state) run with ``Simulation(mirror_wall=False)`` (the baseline) and with
    the default ``mirror_wall=True`` (:mod:`capsulekit.bem.mirror`): velocity evaluations, seconds,
    seconds per evaluation, their ratios, and the steady observables of both.

How long: about 6 minutes at 2562 nodes (the full run dominates; both walls cached after a first
run: 2.3 GB and 0.15 GB under ``$CAPSULEKIT_CACHE``).

How to run
    python benchmarks/mirror_wall.py [--nodes 2562] [--json mirror.json]
"""

from __future__ import annotations

import argparse
import json
import time

import capsulekit as ck

KEYS = ("L", "Lp", "vo_over_V", "delta_p", "time", "velocity_evaluations")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--nodes", type=int, default=2562)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    out = {}
    for mirror in (False, True):
        sim = ck.Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=1.05, capillary_number=0.05,
                            nodes=args.nodes, mirror_wall=mirror)
        sim.capsule_flow()  # load (or factor) the wall outside the timing
        t0 = time.perf_counter()
        summary = sim.run().summary()
        seconds = time.perf_counter() - t0
        row = {k: summary[k] for k in KEYS}
        row.update(outcome=summary["outcome"], seconds=seconds, per_evaluation=seconds / summary["velocity_evaluations"])
        out["mirror" if mirror else "full"] = row
        print(("mirror" if mirror else "full  ") + ": " + ", ".join(f"{k} {v:.6g}" if isinstance(v, float) else f"{k} {v}"
                                                                   for k, v in row.items()), flush=True)
    full, mirror = out["full"], out["mirror"]
    print(f"run full / mirror: {full['seconds'] / mirror['seconds']:.2f}; per evaluation "
          f"{full['per_evaluation'] / mirror['per_evaluation']:.2f}; evaluations {full['velocity_evaluations']} / "
          f"{mirror['velocity_evaluations']}")
    for k in ("L", "Lp", "vo_over_V", "delta_p"):
        print(f"  {k}: full {full[k]:.7g}, mirror {mirror[k]:.7g}, relative difference {mirror[k] / full[k] - 1:+.2e}")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(out, handle, indent=2)


if __name__ == "__main__":
    main()
