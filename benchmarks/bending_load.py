"""Cost of the Helfrich bending load against the velocity evaluation it is part of.

One velocity evaluation of a confined 3D run (``CapsuleFlow.__call__``: membrane load, capsule and
wall single layers, wall solve) with and without ``bending_modulus``, and the bending load
(:func:`capsulekit.fem.bending_load`) and the elastic load alone, all in this process on the same
capsule: NH, a/ℓ = 1.1, the start spheroid in the tube of radius ℓ (uniform 0.1ℓ wall over L_t =
2.5ℓ), at 642, 2562 and 10242 nodes. Reported as ratios (absolute times are noisy here): the
bending load over the elastic load and over a whole evaluation. Warm timings, the median of
``--repeat`` calls.

Run from the repository root (about 2 minutes; the first run factors or loads the wall):

    python benchmarks/bending_load.py
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

import capsulekit as ck
from capsulekit.fem import bending_load, membrane_load


def median_time(f, repeat: int) -> float:
    f()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def measure(nodes: int, repeat: int) -> tuple[float, float, float, float]:
    """Median times [s] of the elastic load, the bending load and an evaluation without and with k_b."""
    sim = ck.Simulation(ck.get_law("nh"), ck.CircularChannel(), 1.1, 0.05, nodes=nodes, wall_element_size=0.1,
                        wall_half_length=2.5, bending_modulus=0.01)
    flow = sim.capsule_flow()
    plain = ck.Simulation(ck.get_law("nh"), ck.CircularChannel(), 1.1, 0.05, nodes=nodes, wall_element_size=0.1,
                          wall_half_length=2.5).capsule_flow(wall=flow.wall)
    x = sim.initial_mesh().points
    return (median_time(lambda: membrane_load(flow.law, flow.reference, x), repeat),
            median_time(lambda: bending_load(x, flow.triangles, 0.01), repeat),
            median_time(lambda: plain(x), repeat), median_time(lambda: flow(x), repeat))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    print(f"{platform.node()} {platform.processor() or platform.machine()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print("nodes | elastic load | bending load | evaluation, k_b = 0 | k_b = 0.01 | bending/elastic | bending/evaluation")
    for nodes in (642, 2562, 10242):
        t_el, t_b, t_0, t_1 = measure(nodes, args.repeat)
        print(f"{nodes} | {t_el * 1e3:.1f} ms | {t_b * 1e3:.1f} ms | {t_0 * 1e3:.0f} ms | {t_1 * 1e3:.0f} ms | "
              f"{t_b / t_el:.1f} | {t_b / t_1:.3f}", flush=True)


if __name__ == "__main__":
    main()
