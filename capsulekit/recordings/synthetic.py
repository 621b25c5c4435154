"""Synthetic recordings: a steady capsule rendered as a bright-field microscope would film it
(paper §II D), with a manifest of the true values it was made from.

The capsule is its mid-plane profile (physics.md §5) drawn as a dark membrane band of thickness
``membrane_um`` centred on the profile (or, with a depth of field, the mean of the bands of its sections
by the planes within it: :class:`Microscope`), the channel walls as dark lines at y = ±W/2, over a background
of grey level ``background`` with a mild vignette; the optics are a Gaussian point-spread function of
standard deviation ``blur_px``, the camera adds Gaussian noise of ``noise`` grey levels and quantises to
8 bits. Between frames the capsule moves downstream (to increasing columns) by v_o / frame rate; its
sub-pixel position is exact to 1/``supersample`` px (the band is drawn on a grid ``supersample`` times
finer and averaged over each pixel).

A :class:`SteadyCapsule` comes from a chart's steady state (:meth:`SteadyCapsule.from_chart`) or a
``capsulekit simulate`` output folder (:meth:`SteadyCapsule.from_simulation`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.path import Path as PolygonPath
from scipy import ndimage

from capsulekit._typing import Array
from capsulekit.errors import CapsulekitError
from capsulekit.recordings.profile import contour_measures

CHANNEL_NAMES = {"CircularChannel": "circular", "SquareChannel": "square", "RectangularChannel": "rectangular"}
"""A simulation's flow class name → its channel."""


EDGE_MARGIN_UM = 3.0
"""By default the capsule's rear is this far inside the field's left edge in the first frame and its front
this far inside the right edge in the last."""


class SourceError(CapsulekitError, ValueError):
    """A steady state to render cannot be had from the given source."""


@dataclass(frozen=True, eq=False)
class SteadyCapsule:
    """A steady mid-plane profile and how fast it goes.

    Attributes
    ----------
    profile
        Closed polygon ``(k, 2)`` (z, y) over ℓ: z along the flow, y across.
    vo_over_V
        Its velocity over the mean flow velocity.
    channel
        ``square``, ``rectangular`` or ``circular``.
    width_over_depth
        W/h of a rectangular channel (1 otherwise).
    description
        Where it came from (law, a/ℓ, Ca, ...), copied into the manifest.
    """

    profile: Array
    vo_over_V: float
    channel: str
    width_over_depth: float = 1.0
    description: dict = field(default_factory=dict)
    mesh: Any = field(default=None, repr=False)

    def section(self, offset: float) -> Array | None:
        """The closed section ``(k, 2)`` (z, y) over ℓ of the capsule by the plane x = ``offset`` (over ℓ),
        parallel to the mid-plane; None where the plane misses it. From the surface ``mesh`` when there is
        one (its smooth surface's section, :func:`~capsulekit.geometry.sections.surface_section`), else from the profile as the meridian of an axisymmetric shape (a tube's chart state):
        y → sign(y) √(y² − x²)."""
        if offset == 0.0:
            return self.profile
        if self.mesh is not None:
            from capsulekit.geometry.sections import surface_section

            loops = surface_section(self.mesh, axis=0, offset=offset)
            return max(loops, key=len)[:, [2, 1]] if loops else None
        if self.channel != "circular":
            raise SourceError("a section off the mid-plane needs the 3D shape (a simulation folder) or an "
                              "axisymmetric one (a tube's chart state)")
        z, y = self.profile[:, 0], self.profile[:, 1]
        keep = np.abs(y) > abs(offset)
        if keep.sum() < 3:
            return None
        return np.stack([z[keep], np.sign(y[keep]) * np.sqrt(y[keep] ** 2 - offset**2)], axis=1)

    @classmethod
    def from_chart(cls, chart: Any, size_ratio: float, capillary_number: float) -> SteadyCapsule:
        """The steady state of ``chart`` (a :class:`capsulekit.charts.Chart`) on its grid node
        (``size_ratio``, ``capillary_number``)."""
        i = np.flatnonzero(np.isclose(chart.size_ratios, size_ratio))
        j = np.flatnonzero(np.isclose(chart.capillary_numbers, capillary_number))
        if not len(i) or not len(j) or not chart.steady[i[0], j[0]]:
            raise SourceError(f"chart {chart.key} has no steady state at a/ℓ {size_ratio:g}, Ca {capillary_number:g} "
                              f"(its nodes: a/ℓ {list(chart.size_ratios)}, Ca {list(chart.capillary_numbers)})")
        row, col = int(i[0]), int(j[0])
        return cls(profile=np.asarray(chart.data["profile"][row, col], dtype=float),
                   vo_over_V=float(chart.observables["vo_over_V"][row, col]), channel=chart.geometry,
                   width_over_depth=float(chart.attrs.get("width_over_depth", 1.0)),
                   description={"source": f"chart {chart.key}", "law": chart.law,
                                "law_parameters": chart.attrs.get("law_parameters", {}),
                                "size_ratio": float(size_ratio), "capillary_number": float(capillary_number)})

    @classmethod
    def from_simulation(cls, folder: str | Path) -> SteadyCapsule:
        """The final shape of a ``capsulekit simulate --out FOLDER`` run (its summary.json and the last
        file of vtk/capsule.pvd), which must have ended steady."""
        import pyvista as pv

        from capsulekit.geometry.mesh import SurfaceMesh
        from capsulekit.observables import mid_plane_profile

        folder = Path(folder)
        try:
            summary = json.loads((folder / "summary.json").read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise SourceError(f"{folder} is not a simulation output folder (summary.json: {err})") from None
        if not summary.get("steady"):
            raise SourceError(f"the run in {folder} did not end steady (outcome {summary.get('outcome')!r})")
        if summary.get("geometry") not in CHANNEL_NAMES:
            raise SourceError(f"the run in {folder} is not in a channel (geometry {summary.get('geometry')!r})")
        vtps = sorted((folder / "vtk").glob("capsule_*.vtp"))
        if not vtps:
            raise SourceError(f"{folder}/vtk holds no capsule_*.vtp: rerun the simulation with --vtk")
        surface = pv.read(vtps[-1])
        mesh = SurfaceMesh(np.asarray(surface.points, dtype=float),
                           np.asarray(surface.faces, dtype=np.int64).reshape(-1, 4)[:, 1:])
        return cls(profile=mid_plane_profile(mesh), vo_over_V=float(summary["vo_over_V"]), mesh=mesh,
                   channel=CHANNEL_NAMES[summary["geometry"]],
                   width_over_depth=float(summary.get("width_over_depth", 1.0)),
                   description={"source": f"simulation {folder}", "law": summary.get("law"),
                                "law_parameters": summary.get("law_parameters"),
                                "size_ratio": summary.get("size_ratio"),
                                "capillary_number": summary.get("capillary_number")})


@dataclass(frozen=True)
class Microscope:
    """How the synthetic frames are made (see the module docstring); grey levels of 8 bits.

    Attributes
    ----------
    pixel_size_um
        Object-plane pixel size [µm].
    rows, cols
        Frame size [px]; the flow goes along the columns.
    membrane_um
        Thickness of the membrane's dark band [µm].
    blur_px
        Standard deviation of the Gaussian point-spread function [px].
    noise
        Standard deviation of the camera noise [grey levels].
    background, contrast, wall_contrast
        Background grey level and the darkening of the membrane band and of the walls.
    supersample
        Sub-pixel grid on which the band is drawn.
    depth_of_field_um
        0: only the mid-plane profile is imaged. Otherwise the membrane seen by a microscope focused on
        the mid-plane with this depth of field [µm]: the mean of the bands of the capsule's sections by
        ``focal_slices`` planes x = const spread evenly over it (:meth:`SteadyCapsule.section`).
    focal_slices
        Planes averaged over the depth of field.
    """

    pixel_size_um: float = 0.425
    rows: int = 256
    cols: int = 1024
    membrane_um: float = 1.0
    blur_px: float = 1.0
    noise: float = 3.0
    background: float = 170.0
    contrast: float = 70.0
    wall_contrast: float = 60.0
    supersample: int = 8
    depth_of_field_um: float = 0.0
    focal_slices: int = 9


def _band(profile_px: Array, shape: tuple[int, int], half_width: float) -> Array:
    """Fraction 0/1 of each cell of a grid ``shape`` (cells of size 1) within ``half_width`` of the closed
    polygon ``profile_px`` (k, 2) (row, col)."""
    rr, cc = np.mgrid[0:shape[0], 0:shape[1]]
    inside = PolygonPath(profile_px[:, ::-1]).contains_points(
        np.stack([cc.ravel() + 0.5, rr.ravel() + 0.5], axis=1)).reshape(shape)
    distance = np.where(inside, ndimage.distance_transform_edt(inside), ndimage.distance_transform_edt(~inside))
    return (distance - 0.5 <= half_width).astype(np.float32)


def render(capsule: SteadyCapsule, *, ell_um: float = 20.0, mean_velocity_mm_s: float = 1.0,
           viscosity_Pa_s: float = 0.1, frames: int = 40, frame_rate_hz: float | None = None,
           start_um: float | None = None, microscope: Microscope | None = None,
           seed: int = 0) -> tuple[np.ndarray, dict]:
    """Frames ``(frames, rows, cols)`` uint8 of ``capsule`` crossing the field, and their manifest.

    Parameters
    ----------
    capsule
        The steady state.
    ell_um
        ℓ [µm] (a tube's radius; √(W h)/2 otherwise).
    mean_velocity_mm_s
        V, the mean flow velocity [mm/s]; v_o = ``capsule.vo_over_V`` V.
    viscosity_Pa_s
        μ [Pa s], with V and the source's Ca giving the membrane's G_s = μ V / Ca in the manifest.
    frames
        Number of frames.
    frame_rate_hz
        Frames per second; by default the capsule goes from ``start_um`` to its front
        :data:`EDGE_MARGIN_UM` inside the field's right edge over the frames.
    start_um
        Area centroid's z in the first frame [µm from the field's left edge] (default: the rear
        :data:`EDGE_MARGIN_UM` inside the left edge).
    microscope
        Optics and camera (:class:`Microscope` defaults).
    seed
        Of the noise.

    Returns
    -------
    frames, manifest
        The manifest holds the true L_um, La_um, Lp_um, S_um2, a_app_um, perimeter_um, vo_mm_s, the
        channel (channel_width_um, channel_depth_um, ell_um), μ, V, G_s, the source's description, the
        microscope, the axis row and each frame's centroid column (pixel centres on integers).
    """
    mic = microscope or Microscope()
    p, s = mic.pixel_size_um, mic.supersample
    zy = capsule.profile * ell_um
    truth = contour_measures(zy, ell_um)
    zy = zy - np.array([truth["zc"], 0.0])
    vo_um_s = capsule.vo_over_V * mean_velocity_mm_s * 1000.0
    rear, front = -float(zy[:, 0].min()), float(zy[:, 0].max())
    start = rear + EDGE_MARGIN_UM if start_um is None else start_um
    if frame_rate_hz is None:
        frame_rate_hz = vo_um_s * max(frames - 1, 1) / max(mic.cols * p - front - EDGE_MARGIN_UM - start, p)
    width = ell_um * 2.0 * (math.sqrt(capsule.width_over_depth) if capsule.channel == "rectangular" else 1.0)
    depth = width / capsule.width_over_depth if capsule.channel == "rectangular" else width
    axis_row = (mic.rows - 1) / 2.0 + 0.3  # off the pixel grid on purpose

    margin = mic.membrane_um / p + 4.0 * mic.blur_px + 4.0
    zmin, zmax = zy[:, 0].min() / p - margin, zy[:, 0].max() / p + margin
    ymax = np.abs(zy[:, 1]).max() / p + margin
    r0 = math.floor(axis_row - ymax)
    nr, nc = math.ceil(axis_row + ymax) - r0 + 1, math.ceil(zmax - zmin) + 2
    if r0 < 0 or r0 + nr > mic.rows or width / p >= mic.rows:
        raise SourceError(f"a {width:g} µm channel does not fit {mic.rows} rows of {p:g} µm: give a smaller "
                          "ell_um or more rows")
    # fine grid: a fine cell (i, j) covers pixel row r0 + i // s, its centre at pixel row r0 − 0.5 + (i + 0.5)/s
    offsets = (np.linspace(-0.5, 0.5, mic.focal_slices) * mic.depth_of_field_um / ell_um
               if mic.depth_of_field_um > 0 else np.zeros(1))
    bands = []
    for offset in offsets:
        section = capsule.section(float(offset))
        if section is None:
            continue
        zy_k = section * ell_um - np.array([truth["zc"], 0.0])
        fine = np.stack([(axis_row - zy_k[:, 1] / p - r0 + 0.5) * s,
                         (zy_k[:, 0] / p - math.floor(zmin) + 0.5) * s], axis=1)
        bands.append(_band(fine, (nr * s, (nc + 1) * s), 0.5 * mic.membrane_um / p * s))
    band = np.mean(bands, axis=0)

    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:mic.rows, 0:mic.cols].astype(np.float32)
    vignette = 1.0 - 0.08 * ((cols - mic.cols / 2) / mic.cols) ** 2 - 0.05 * ((rows - mic.rows / 2) / mic.rows) ** 2
    wall_sigma = max(0.75 / p, 0.5)  # walls: dark Gaussian lines ~1.5 µm wide, centred at y = ±W/2
    walls = sum(np.exp(-0.5 * ((rows - (axis_row + sign * width / 2 / p)) / wall_sigma) ** 2) for sign in (-1, 1))
    empty = ndimage.gaussian_filter(mic.background * vignette - mic.wall_contrast * walls, mic.blur_px)

    out = np.empty((frames, mic.rows, mic.cols), dtype=np.uint8)
    centres = []
    for k in range(frames):
        zc_px = (start + vo_um_s * k / frame_rate_hz) / p  # column of the area centroid
        shift = zc_px + math.floor(zmin)  # column of the fine grid's pixel 0
        whole, frac = math.floor(shift), round((shift - math.floor(shift)) * s)
        whole, frac = (whole + 1, 0) if frac == s else (whole, frac)
        moved = np.pad(band, ((0, 0), (frac, 0)))[:, :(nc + 1) * s] if frac else band
        coverage = moved.reshape(nr, s, nc + 1, s).mean(axis=(1, 3))
        coverage = ndimage.gaussian_filter(coverage, mic.blur_px, mode="constant")
        image = empty.copy()
        c0, c1 = max(whole, 0), min(whole + nc + 1, mic.cols)
        if c1 > c0:
            image[r0:r0 + nr, c0:c1] -= mic.contrast * coverage[:, c0 - whole:c1 - whole]
        centres.append(whole + frac / s - math.floor(zmin))
        image += rng.normal(0.0, mic.noise, image.shape).astype(np.float32) if mic.noise else 0.0
        out[k] = np.clip(np.round(image), 0, 255).astype(np.uint8)

    G_s = (viscosity_Pa_s * mean_velocity_mm_s * 1e-3 / capsule.description["capillary_number"]
           if capsule.description.get("capillary_number") else None)
    manifest = {
        "L_um": truth["L"], "La_um": truth["La"], "Lp_um": truth["Lp"], "S_um2": truth["S"],
        "a_app_um": truth["a_app"], "perimeter_um": truth["perimeter"], "vo_mm_s": vo_um_s / 1000.0,
        "channel": capsule.channel, "channel_width_um": width, "channel_depth_um": depth, "ell_um": ell_um,
        "viscosity_Pa_s": viscosity_Pa_s, "mean_velocity_mm_s": mean_velocity_mm_s, "shear_modulus_N_m": G_s,
        "vo_over_V": capsule.vo_over_V, "frame_rate_hz": frame_rate_hz, "frames": frames,
        "pixel_size_um": p, "microscope": asdict(mic), "axis_row_px": axis_row,
        "centroid_col_px": centres, "seed": seed, **capsule.description,
    }
    return out, manifest


def sidecar(manifest: dict) -> dict:
    """The metadata file (sidecar) of a rendered recording."""
    numbers = ("pixel_size_um", "frame_rate_hz", "channel_width_um", "channel_depth_um", "viscosity_Pa_s")
    return {**{k: float(manifest[k]) for k in numbers}, "channel": manifest["channel"],
            "flow_direction": "left-to-right"}


def write_synthetic(frames: np.ndarray, manifest: dict, folder: str | Path) -> list[Path]:
    """A rendered recording into ``folder``: ``frames.tif`` (multi-page TIFF), ``meta.yaml`` (its sidecar:
    ``capsulekit measure FOLDER/frames.tif --meta FOLDER/meta.yaml``) and ``manifest.json`` (the truth)."""
    import tifffile
    import yaml

    from capsulekit.output._atomic import atomic_write

    folder = Path(folder)

    def tiff(tmp: Path) -> None:
        tifffile.imwrite(tmp, frames, photometric="minisblack")

    def text(content: str) -> Callable[[Path], None]:
        def write(tmp: Path) -> None:
            tmp.write_text(content)
        return write

    return [atomic_write(folder / "frames.tif", tiff),
            atomic_write(folder / "meta.yaml", text(yaml.safe_dump(sidecar(manifest)))),
            atomic_write(folder / "manifest.json", text(json.dumps(manifest, indent=2, default=float)))]
