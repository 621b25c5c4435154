"""Speed of `capsulekit measure` on a 1000-frame 1024 × 256 recording (recordings issue benchmark).

Renders four synthetic capsules (the shipped NH tube chart at a/ℓ 1.0, 1.05, 1.1, 1.15, Ca 0.03, ℓ = 20
µm, blur 1 px, noise 3 grey levels) crossing the field one after the other, 250 frames each, into one
1000-frame multi-page TIFF in a temporary folder; then times reading it and measuring every capsule
(`measure_file`), writing the tables (`write_tables`), and the overlays and rerun recording, and
prints the measured capsules against their truth.

How long: about 1.5 minutes on the 2-core machine (the rendering takes about as long as the measuring).

    python benchmarks/measure_speed.py
    python benchmarks/measure_speed.py --frames 200     # a quick look
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import tifffile
import yaml

from capsulekit.charts import find_chart, shipped_charts
from capsulekit.recordings import (
    Microscope,
    SteadyCapsule,
    measure_file,
    render,
    write_overlays,
    write_rerun,
    write_tables,
)
from capsulekit.recordings.synthetic import sidecar


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1000)
    args = parser.parse_args()
    chart = find_chart(shipped_charts(), law="nh", geometry="circular")
    per = args.frames // 4
    t0 = time.perf_counter()
    parts, truths = [], []
    rate = None  # the first capsule's, crossing the field in its frames; the others at the same rate
    for k, a in enumerate((1.0, 1.05, 1.1, 1.15)):
        frames, truth = render(SteadyCapsule.from_chart(chart, a, 0.03), frames=per, frame_rate_hz=rate,
                               microscope=Microscope(rows=256, cols=1024, blur_px=1.0, noise=3.0), seed=k)
        rate = truth["frame_rate_hz"]
        parts.append(frames)
        truths.append(truth)
    rendered = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        os.environ.setdefault("MESA_SHADER_CACHE_DIR", tmp)
        path = Path(tmp) / "frames.tif"
        tifffile.imwrite(path, np.concatenate(parts), photometric="minisblack")
        meta = Path(tmp) / "meta.yaml"
        meta.write_text(yaml.safe_dump({**sidecar(truths[0]), "frame_rate_hz": float(rate)}))
        t1 = time.perf_counter()
        recording, measured = measure_file(path, meta)
        t2 = time.perf_counter()
        write_tables(measured, Path(tmp) / "out")
        t3 = time.perf_counter()
        write_overlays(measured, recording.frames, Path(tmp) / "out")
        write_rerun(measured, recording.frames, Path(tmp) / "out" / "recording.rrd")
        t4 = time.perf_counter()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, numpy {np.__version__}")
    print(f"recording: {args.frames} frames of {parts[0].shape[2]} x {parts[0].shape[1]} px, "
          f"{len(measured.capsules)} capsules measured of {measured.summary['capsules_found']} found, "
          f"frames used {measured.summary['frames_used']}, rejections {measured.summary['rejections']}, "
          f"not measured {measured.summary['unmeasured_capsules']}")
    print(f"render {rendered:.1f} s | read + measure {t2 - t1:.1f} s ({1000 * (t2 - t1) / args.frames:.1f} ms/frame)"
          f" | tables {t3 - t2:.2f} s | overlays + rerun {t4 - t3:.1f} s")
    for row, truth in zip(measured.capsules, truths, strict=False):
        print(f"  capsule {row['capsule']}: L {row['L_um'] - truth['L_um']:+.3f} µm, L_p "
              f"{row['Lp_um'] - truth['Lp_um']:+.3f} µm, a_app {row['a_app_um'] - truth['a_app_um']:+.3f} µm, "
              f"v_o {100 * (row['vo_mm_s'] / truth['vo_mm_s'] - 1):+.2f} %")


if __name__ == "__main__":
    main()
