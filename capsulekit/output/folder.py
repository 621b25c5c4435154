"""The output folder of a run, checked before any computation.

A run writes ``summary.json``, ``vtk/``, ``capsule.rrd`` and ``figures/`` (:data:`RUN_ENTRIES`) into
one folder. Before the first time step, :func:`prepare_run_folder` makes sure that the folder can
take them — it can be created and written to, its disk has room for the run — and that it holds no
other run: a folder with a run in it is refused, or, with ``overwrite``, cleared of that run's
entries, so that a new run is never mixed with stale files.
"""

from __future__ import annotations

import os
import shutil
import uuid
from pathlib import Path

from capsulekit.errors import OutputFolderError

RUN_ENTRIES = ("summary.json", "vtk", "capsule.rrd", "figures")
"""What a run writes into its folder (``capsulekit simulate``); a folder holding any of them holds a run."""

SNAPSHOT_BYTES_PER_NODE = 400
"""Upper bound of the bytes one saved snapshot writes per capsule node, VTK step file and rerun
recording together (measured on a 642-node run: 110 B per node for each ``.vtp`` step, 108 B per node
and snapshot for the ``.rrd`` with its static wall: 220 B, with room for a longer run's compression
and the rerun wall of a finer channel)."""

FIGURE_BYTES = 20_000_000
"""Room kept for the figures (PNGs and the GIF, a few MB)."""


def expected_run_bytes(nodes: int, snapshots: int) -> int:
    """Disk space [bytes] a run with ``nodes`` capsule nodes and ``snapshots`` saved states may take."""
    return nodes * snapshots * SNAPSHOT_BYTES_PER_NODE + FIGURE_BYTES


def _stale_entries(folder: Path) -> list[Path]:
    named = [folder / name for name in RUN_ENTRIES if (folder / name).exists()]
    return named + sorted(folder.glob(".capsule.rrd.*.part"))  # a recording cut by a hard kill


def prepare_run_folder(folder: str | Path, *, overwrite: bool = False, expected_bytes: int = 0) -> Path:
    """Create ``folder`` if needed and check that it can take a run; returns it as a Path.

    Parameters
    ----------
    folder
        The run's output folder.
    overwrite
        If the folder holds a run (any of :data:`RUN_ENTRIES`), delete those entries (only those:
        other files are the user's) instead of refusing.
    expected_bytes
        Free disk space the run needs (:func:`expected_run_bytes`).

    Raises
    ------
    OutputFolderError
        The folder is a file, cannot be created or written to, its disk has less than
        ``expected_bytes`` free, or it holds a run and ``overwrite`` is False.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputFolderError(f"output folder {folder} is a file; choose another --out")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputFolderError(f"cannot create the output folder {folder}: {err.strerror or err}") from None
    stale = _stale_entries(folder)
    if stale and not overwrite:
        names = ", ".join(p.name for p in stale)
        raise OutputFolderError(f"output folder {folder} already holds a run ({names}); pass --overwrite to "
                                "replace it, or choose another --out")
    probe = folder / f".capsulekit-write-test-{uuid.uuid4().hex[:8]}"
    try:
        with open(probe, "wb") as handle:
            handle.write(b"\0" * 4096)
            handle.flush()
            os.fsync(handle.fileno())
    except OSError as err:
        raise OutputFolderError(f"cannot write into the output folder {folder}: {err.strerror or err}") from None
    finally:
        probe.unlink(missing_ok=True)
    free = shutil.disk_usage(folder).free
    if free < expected_bytes:
        raise OutputFolderError(f"the disk of {folder} has {free / 1e6:.0f} MB free, and this run may write "
                                f"{expected_bytes / 1e6:.0f} MB; free some space, save fewer snapshots "
                                "(--save-interval, --no-vtk, --no-rerun) or choose another --out")
    for path in stale:
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()
    return folder
