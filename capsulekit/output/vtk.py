"""A run as a ParaView time series: one VTK XML PolyData file per snapshot and a ``.pvd`` collection.

:class:`VTKSeries` is a :class:`~capsulekit.output.snapshot.SnapshotSink`. In its folder it leaves

- ``<name>_00000.vtp``, ``<name>_00001.vtp``, ...: the capsule surface at each saved time, with the
  cell data of :meth:`Snapshot.cell_data` (``lambda1``, ``lambda2``, ``tension1``, ``tension2``,
  ``isotropic_tension``, ``compressed`` as 0/1), the point data of :meth:`Snapshot.point_data`
  (``load``, a 3-component vector) and as field data the time (``time``, and ``TimeValue``, the
  name VTK readers take the time from when the files are opened as a plain file series) and
  one array per scalar observable;
- ``<name>.pvd``: the collection listing those files with their times (open this one in ParaView);
- ``channel.vtp``: the channel boundary, written once at the start (bounded flows only), with the
  triangle labels as cell data ``label`` (0 wall, 1 inlet, 2 outlet). It is static, so it is not
  part of the collection: open it next to the ``.pvd``;
- ``run.json``: the run's description (parameters).

Units are those of the run (see :mod:`capsulekit.output.snapshot`). Every file is written under a
temporary name in the same folder and renamed into place, and the ``.pvd`` is rewritten after each
snapshot, so an interrupted run leaves a valid series of the snapshots saved so far. pyvista (VTK)
is imported when the first file is written, not with capsulekit.
"""

from __future__ import annotations

import json
import logging
import numbers
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from capsulekit._typing import Array
from capsulekit.errors import ParameterError
from capsulekit.geometry.mesh import SurfaceMesh
from capsulekit.output._atomic import atomic_write
from capsulekit.output.snapshot import Snapshot

if TYPE_CHECKING:
    import pyvista as pv

log = logging.getLogger(__name__)

CHANNEL_FILE = "channel.vtp"
DESCRIPTION_FILE = "run.json"


def _write_text(text: str) -> Callable[[Path], None]:
    """A writer for :func:`atomic_write` putting ``text`` (UTF-8) in the file it is given."""

    def write(tmp: Path) -> None:
        tmp.write_text(text, encoding="utf-8")

    return write


def polydata(mesh: SurfaceMesh, *, cell_data: dict[str, Array] | None = None,
             point_data: dict[str, Array] | None = None,
             field_data: dict[str, float] | None = None) -> pv.PolyData:
    """``mesh`` as a triangle ``pyvista.PolyData`` carrying the given arrays.

    Parameters
    ----------
    mesh
        The surface; its ``labels``, if any, become the cell array ``label``.
    cell_data
        Arrays of shape ``(m, ...)``, one row per triangle.
    point_data
        Arrays of shape ``(n, ...)``, one row per node (``(n, 3)`` arrays are vectors).
    field_data
        Scalars, each stored as a one-value field array.
    """
    import pyvista as pv  # here, so that importing capsulekit does not load VTK

    poly = pv.PolyData.from_regular_faces(np.array(mesh.points), np.array(mesh.triangles, dtype=int))
    if mesh.labels is not None:
        poly.cell_data["label"] = np.array(mesh.labels)
    for key, values in (cell_data or {}).items():
        poly.cell_data[key] = np.array(values)
    for key, values in (point_data or {}).items():
        poly.point_data[key] = np.array(values)
    for key, value in (field_data or {}).items():
        poly.field_data[key] = np.array([value], dtype=np.float64)
    return poly


def save_polydata(poly: pv.PolyData, path: Path) -> Path:
    """Write ``poly`` as a binary, zlib-compressed VTK XML PolyData file (``.vtp``), atomically."""

    def write(tmp: Path) -> None:
        poly.save(tmp, binary=True, recompute_normals=False)

    return atomic_write(path, write)


def pvd_text(entries: list[tuple[float, str]]) -> str:
    """A ParaView collection (``.pvd``) listing ``(time, file name)`` pairs, one part each."""
    byte_order = "LittleEndian" if sys.byteorder == "little" else "BigEndian"
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order=byte_order)
    collection = ET.SubElement(root, "Collection")
    for time, file in entries:
        ET.SubElement(collection, "DataSet", timestep=repr(float(time)), group="", part="0", file=file)
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _json_default(value: object) -> object:
    """JSON form of the NumPy scalars and arrays and the paths a description may hold."""
    if isinstance(value, np.generic | np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} in the run description is not JSON serializable")


def _scalars(observables: dict) -> dict[str, float]:
    """The real scalar entries of ``observables`` as floats (others are skipped)."""
    return {k: float(v) for k, v in observables.items()
            if isinstance(v, numbers.Real) and not isinstance(v, bool)}


class VTKSeries:
    """Snapshot sink writing a ParaView time series (see the module docstring for the files).

    Parameters
    ----------
    folder
        Output folder, created by :meth:`start` if missing.
    name
        Stem of the step files ``<name>_<index:05d>.vtp`` and of the collection ``<name>.pvd``.

    Attributes
    ----------
    files
        Paths of the step files written so far, in time order.
    times
        Their times [ℓ/V] (1/γ̇ in shear).
    description
        The run's description given to :meth:`start` (also in ``run.json``).
    channel_path
        Path of ``channel.vtp``, None in unbounded flow or before :meth:`start`.

    Examples
    --------
    Pass it to a run, ``simulation.run(outputs=[VTKSeries("out")], save_interval=0.1)``, then open
    ``out/capsule.pvd`` in ParaView.

    >>> VTKSeries("out", name="shear").pvd_path.as_posix()
    'out/shear.pvd'
    """

    def __init__(self, folder: Path | str, *, name: str = "capsule") -> None:
        if not name or Path(name).name != name or name in (".", ".."):
            raise ParameterError(f"name must be a plain file stem, got {name!r}")
        self.folder = Path(folder)
        self.name = name
        self.files: list[Path] = []
        self.times: list[float] = []
        self.description: dict | None = None
        self.channel_path: Path | None = None
        self._started = False
        self._closed = False

    @property
    def pvd_path(self) -> Path:
        """The collection file ``<folder>/<name>.pvd``."""
        return self.folder / f"{self.name}.pvd"

    @property
    def description_path(self) -> Path:
        """The run description ``<folder>/run.json``."""
        return self.folder / DESCRIPTION_FILE

    def step_path(self, index: int) -> Path:
        """The file of snapshot number ``index`` (from 0): ``<folder>/<name>_<index:05d>.vtp``."""
        return self.folder / f"{self.name}_{index:05d}.vtp"

    def start(self, description: dict, boundary: SurfaceMesh | None) -> None:
        """Create the folder, write ``run.json`` and, if ``boundary`` is given, ``channel.vtp``.

        Parameters
        ----------
        description
            The run's parameters, JSON-ready.
        boundary
            Channel boundary mesh with labels 0 wall, 1 inlet, 2 outlet; None in unbounded flow.
        """
        self.folder.mkdir(parents=True, exist_ok=True)
        stale = sorted(self.folder.glob(f"{self.name}_[0-9][0-9][0-9][0-9][0-9].vtp"))
        if stale:
            log.warning("%s already holds %d %s_*.vtp files; they are overwritten or left out of %s",
                        self.folder, len(stale), self.name, self.pvd_path.name)
        self.files, self.times = [], []
        self.description = description
        text = json.dumps(description, indent=2, default=_json_default) + "\n"
        atomic_write(self.description_path, _write_text(text))
        self.channel_path = None
        if boundary is not None:
            self.channel_path = save_polydata(polydata(boundary), self.folder / CHANNEL_FILE)
        self._started, self._closed = True, False
        log.info("writing VTK series %s", self.pvd_path)

    def write(self, snapshot: Snapshot) -> None:
        """Write the next step file and rewrite the ``.pvd`` to include it.

        If writing the step file or the collection fails or is interrupted, nothing is left under
        the step file's name, the collection is left as it was and the error propagates; the next
        call reuses the index.
        """
        if not self._started or self._closed:
            raise RuntimeError("VTKSeries.write needs start() first and no close() since")
        time = float(snapshot.time)
        if self.times and time <= self.times[-1]:
            log.warning("snapshot time %r does not follow the previous one, %r", time, self.times[-1])
        fields = _scalars(snapshot.observables)
        fields.update(time=time, TimeValue=time)
        poly = polydata(snapshot.mesh, cell_data=snapshot.cell_data(), point_data=snapshot.point_data(),
                        field_data=fields)
        path = self.step_path(len(self.files))
        files, times = [*self.files, path], [*self.times, time]
        try:  # an interrupt anywhere in here leaves no step file that the collection does not list
            save_polydata(poly, path)
            atomic_write(self.pvd_path, _write_text(pvd_text([(t, p.name) for t, p in zip(times, files, strict=True)])))
        except BaseException:
            path.unlink(missing_ok=True)
            if self.files:  # the collection as it was (the rename may have happened before the interrupt)
                atomic_write(self.pvd_path, _write_text(pvd_text(list(zip(self.times, [f.name for f in self.files],
                                                                              strict=True)))))
            else:
                self.pvd_path.unlink(missing_ok=True)
            raise
        self.files, self.times = files, times
        log.debug("wrote %s (t = %g)", path.name, time)

    def close(self, outcome: str | None = None) -> None:
        """Finish the series (the ``.pvd`` is complete after every :meth:`write`, whatever the
        ``outcome``: it is the run's summary's to say); idempotent."""
        if self._started and not self._closed:
            log.info("VTK series %s: %d steps (%s)", self.pvd_path, len(self.files), outcome or "closed")
        self._closed = True
