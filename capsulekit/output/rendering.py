"""Off-screen 3-D rendering of a snapshot: the capsule coloured by its isotropic tension.

pyvista (VTK) is imported when a render is asked for, so that importing :mod:`capsulekit.output`
stays cheap. Rendering needs an off-screen OpenGL context (OSMesa or EGL builds of VTK work without
a display); without a display VTK is pointed at EGL when the system has it
(:func:`choose_headless_window`), which it would otherwise reach only after a warning about the
missing X server.
"""

from __future__ import annotations

import ctypes.util
import os
from pathlib import Path
from typing import Any

import numpy as np

from capsulekit.geometry.channel_mesh import WALL
from capsulekit.geometry.mesh import SurfaceMesh
from capsulekit.output._atomic import atomic_write
from capsulekit.output.snapshot import Snapshot

TENSION_TITLE = "isotropic tension τ/G_s"
"""Title of the scalar bar (and name of the cell array) of :func:`render_tension`."""

WALL_MARGIN = 1.0
"""Length of channel wall drawn on each side of the capsule, in the units of the run (ℓ)."""

CHANNEL_VIEW = (1.0, 0.45, 0.35)
"""Default camera direction with a boundary (from the side, axis z across the image); without one
(simple shear) the camera looks down the vorticity axis z onto the shear plane: :data:`SHEAR_VIEW`."""

SHEAR_VIEW = (0.25, 0.35, 1.0)

WALL_OPACITY = 0.35
"""Opacity of the wall; its faces turned to the camera are culled, so it never hides the capsule."""


OPENGL_WINDOW_VARIABLE = "VTK_DEFAULT_OPENGL_WINDOW"
"""VTK's run-time choice of render window (docs.vtk.org, "Runtime settings")."""


def choose_headless_window(environ: os._Environ[str] | dict[str, str] = os.environ) -> str | None:
    """Point VTK at its EGL render window when there is no display, EGL is installed and nobody chose.

    VTK ≥ 9.4 tries X first and falls back to EGL, printing "bad X server connection" on the way;
    choosing EGL up front renders the same image without the warning. A user's own
    ``VTK_DEFAULT_OPENGL_WINDOW`` is left alone, as is any machine with ``DISPLAY`` or
    ``WAYLAND_DISPLAY`` set or without ``libEGL`` (VTK's own order then decides).

    Returns
    -------
    str or None
        The window now chosen in ``environ``, or None where it was left to VTK.
    """
    if OPENGL_WINDOW_VARIABLE in environ:
        return environ[OPENGL_WINDOW_VARIABLE]
    if environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY") or ctypes.util.find_library("EGL") is None:
        return None
    environ[OPENGL_WINDOW_VARIABLE] = "vtkEGLRenderWindow"
    return environ[OPENGL_WINDOW_VARIABLE]


def _font_file() -> str | None:
    """DejaVu Sans from matplotlib's data (VTK's own fonts lack τ), or None if it is missing."""
    import matplotlib

    path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
    return str(path) if path.is_file() else None


def _use_font(text_property: Any, font_file: str | None) -> None:
    if font_file is not None:
        text_property.SetFontFamily(4)  # VTK_FONT_FILE
        text_property.SetFontFile(font_file)


def _polydata(points: np.ndarray, triangles: np.ndarray) -> Any:
    import pyvista as pv

    faces = np.hstack([np.full((len(triangles), 1), 3, dtype=np.int64), triangles]).ravel()
    return pv.PolyData(np.asarray(points, dtype=float), faces)


def _wall_near(boundary: SurfaceMesh, z_range: tuple[float, float]) -> Any | None:
    """The wall triangles (label 0) of ``boundary`` whose centroids lie within ``z_range``."""
    keep = np.ones(boundary.n_triangles, dtype=bool)
    if boundary.labels is not None:
        keep &= boundary.labels == WALL
    z = boundary.triangle_centroids[:, 2]
    keep &= (z >= z_range[0]) & (z <= z_range[1])
    if not keep.any():
        return None
    return _polydata(boundary.points, boundary.triangles[keep]).clean()


def render_tension(snapshot: Snapshot, path: str | Path, *, boundary: SurfaceMesh | None = None,
                   window_size: tuple[int, int] = (1024, 768),
                   view: tuple[float, float, float] | None = None) -> Path:
    """Render the capsule coloured by the isotropic tension (τ1 + τ2)/2 to a PNG.

    Parameters
    ----------
    snapshot
        The state to draw (cell data ``isotropic_tension`` [G_s]).
    path
        Target PNG, written atomically (temporary sibling, then rename).
    boundary
        Channel boundary mesh; its wall (label 0) is drawn translucent over
        :data:`WALL_MARGIN` on either side of the capsule. None (shear) draws no wall.
    window_size
        Image size (width, height) in pixels.
    view
        Direction from the capsule to the camera, y up; default :data:`CHANNEL_VIEW` with a
        boundary, :data:`SHEAR_VIEW` without.

    Returns
    -------
    Path
        ``path``.
    """
    import pyvista as pv
    from PIL import Image

    mesh = snapshot.mesh
    capsule = _polydata(mesh.points, mesh.triangles)
    capsule.cell_data[TENSION_TITLE] = snapshot.isotropic_tension
    choose_headless_window()
    plotter: Any = pv.Plotter(off_screen=True, window_size=list(window_size))  # pyvista's stubs trip mypy
    try:
        plotter.set_background("white")
        plotter.add_mesh(capsule, scalars=TENSION_TITLE, preference="cell", cmap="viridis",
                         show_edges=False, smooth_shading=False,
                         scalar_bar_args={"title": TENSION_TITLE, "color": "black", "vertical": True,
                                          "position_x": 0.85, "position_y": 0.1})
        z = mesh.points[:, 2]
        if boundary is not None:
            wall = _wall_near(boundary, (float(z.min()) - WALL_MARGIN, float(z.max()) + WALL_MARGIN))
            if wall is not None:
                plotter.add_mesh(wall, color="lightgrey", opacity=WALL_OPACITY, culling="front")
        font = _font_file()
        bar = plotter.scalar_bars[TENSION_TITLE]
        _use_font(bar.GetTitleTextProperty(), font)
        _use_font(bar.GetLabelTextProperty(), font)
        text = plotter.add_text(f"t = {snapshot.time:.3g}", position="upper_left", font_size=12, color="black")
        _use_font(text.GetTextProperty(), font)
        if view is None:
            view = CHANNEL_VIEW if boundary is not None else SHEAR_VIEW
        plotter.view_vector(view, viewup=(0.0, 1.0, 0.0))
        plotter.reset_camera(bounds=capsule.bounds)
        plotter.camera.zoom(1.1)
        image = np.asarray(plotter.screenshot(None, return_img=True))
    finally:
        plotter.close()
    return atomic_write(path, lambda tmp: Image.fromarray(image).save(tmp, format="PNG"))
