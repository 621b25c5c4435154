"""Figures of a run: profiles (paper Fig. 3), time histories, a 3-D tension render and a GIF.

The plotting functions return :class:`matplotlib.figure.Figure` objects built with the
object-oriented API (no pyplot state, any backend). :class:`FigureSet` is the
:class:`~capsulekit.output.snapshot.SnapshotSink` that writes them all at the end of a run. Lengths
are over ℓ in channels (over a in simple shear), times over ℓ/V (over 1/γ̇).

The channel section is drawn as the run sees it, rescaled to ℓ = 1: the square |x|, |y| ≤ 1, the
circle r ≤ 1, and the W × h rectangle with half-width √(W/h) along y and half-depth √(h/W) along x
(ℓ = √(W h)/2, paper eq. 1). Without a known geometry in the description, the extent is read off
the boundary mesh.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from capsulekit._typing import Array
from capsulekit.errors import MeshError, ParameterError
from capsulekit.geometry.channel_mesh import WALL
from capsulekit.geometry.mesh import SurfaceMesh
from capsulekit.geometry.sections import plane_section
from capsulekit.observables import widest_cross_section
from capsulekit.output._atomic import atomic_write
from capsulekit.output.rendering import render_tension
from capsulekit.output.snapshot import Snapshot

log = logging.getLogger(__name__)

DPI = 120
"""Resolution of the PNG figures [dots per inch]."""

MAX_FRAMES = 200
""":class:`FigureSet` keeps at most about this many frames for the animation."""

HISTORY_LABELS = {
    "L": r"$L/\ell$", "Lp": r"$L_p/\ell$", "vo_over_V": r"$v_o/V$", "area": r"$A/4\pi a^2$",
    "volume_drift": r"$V/V_0 - 1$", "D12": r"$D_{12}$", "angle_deg": r"$\theta$ [°]",
}
"""Observables drawn by :func:`history_figure`, in panel order, with their axis labels."""

SHEAR = "SimpleShear"
_CHANNEL_COLOUR, _WALL_FILL = "0.25", "0.88"


@dataclass(frozen=True)
class ChannelSection:
    """Cross-section of a channel, lengths over ℓ: |x| ≤ ``half_depth``, |y| ≤ ``half_width``, or
    the disk of radius ``half_width`` when ``round``."""

    half_depth: float
    half_width: float
    round: bool = False

    def patch(self) -> Circle | Rectangle:
        """The section outline as an unfilled matplotlib patch in the (x, y) plane."""
        if self.round:
            return Circle((0.0, 0.0), self.half_width, fill=False, edgecolor=_CHANNEL_COLOUR, linewidth=1.5)
        return Rectangle((-self.half_depth, -self.half_width), 2 * self.half_depth, 2 * self.half_width,
                         fill=False, edgecolor=_CHANNEL_COLOUR, linewidth=1.5)


def _rectangular(description: dict) -> ChannelSection:
    ratio = float(description["width_over_depth"])  # W/h, with W h = 4 ℓ²
    return ChannelSection(half_depth=1.0 / math.sqrt(ratio), half_width=math.sqrt(ratio))


_SECTIONS: dict[str, Callable[[dict], ChannelSection]] = {
    "SquareChannel": lambda d: ChannelSection(1.0, 1.0),
    "CircularChannel": lambda d: ChannelSection(1.0, 1.0, round=True),
    "RectangularChannel": _rectangular,
}


def channel_section(description: dict, boundary: SurfaceMesh | None = None) -> ChannelSection | None:
    """The run's channel section from its description, else from its boundary mesh; None in shear.

    From a boundary, the extent is that of its wall nodes (label 0); the section counts as round
    when no wall node lies farther from the axis than the largest |x| (no corners).
    """
    geometry = description.get("geometry")
    if geometry == SHEAR:
        return None
    if geometry in _SECTIONS and (geometry != "RectangularChannel" or "width_over_depth" in description):
        return _SECTIONS[geometry](description)
    if boundary is None:
        return None
    tri = boundary.triangles if boundary.labels is None else boundary.triangles[boundary.labels == WALL]
    xy = boundary.points[np.unique(tri), :2]
    hx, hy = float(np.abs(xy[:, 0]).max()), float(np.abs(xy[:, 1]).max())
    return ChannelSection(hx, hy, round=bool(np.hypot(xy[:, 0], xy[:, 1]).max() < 1.01 * hx))


def _closed(polygon: Array) -> Array:
    return np.vstack([polygon, polygon[:1]])


def _section(mesh: SurfaceMesh, axis: int, columns: list[int]) -> Array | None:
    """Longest loop of the section by the plane x[axis] = 0, as (k, 2) in ``columns``."""
    try:
        loops = plane_section(mesh, axis=axis, offset=0.0)
    except MeshError:
        return None
    return loops[0][:, columns] if loops else None


def _main_section(snapshot: Snapshot, shear: bool) -> Array | None:
    """What the left panel and the animation show: the (z, y) mid-plane profile in channels, the
    (x, y) shear-plane section z = 0 in simple shear."""
    return _section(snapshot.mesh, 2, [0, 1]) if shear else snapshot.profile()


def _cross_section(snapshot: Snapshot, shear: bool) -> Array | None:
    """The right panel: the xy section at the widest point in channels, the (z, y) plane x = 0 in shear."""
    if shear:
        return snapshot.profile()
    try:
        return widest_cross_section(snapshot.mesh)
    except (MeshError, IndexError):
        return None


def _draw_walls(ax: Axes, section: ChannelSection | None) -> None:
    """The walls y = ±half-width of the mid-plane (x = 0), with the solid shaded beyond them."""
    if section is None:
        return
    w = section.half_width
    for sign in (1.0, -1.0):
        ax.axhline(sign * w, color=_CHANNEL_COLOUR, linewidth=1.5)
        ax.axhspan(sign * w, sign * 1.12 * w, color=_WALL_FILL, zorder=0)
    ax.set_ylim(-1.12 * w, 1.12 * w)


def _fmt(observables: dict, key: str, spec: str = ".3f") -> str:
    value = observables.get(key)
    return "n/a" if value is None or not np.isfinite(value) else format(value, spec)


def _title(snapshot: Snapshot, description: dict, shear: bool) -> str:
    size = "" if shear else f"a/ℓ = {description.get('size_ratio', math.nan):g}, "
    head = (f"{description.get('law', '?')}, {size}Ca = {description.get('capillary_number', math.nan):g}, "
            f"t = {snapshot.time:.3g}")
    obs = snapshot.observables
    if shear:
        tail = f"D12 = {_fmt(obs, 'D12', '.4f')}, θ = {_fmt(obs, 'angle_deg', '.1f')}°"
    else:
        tail = f"L = {_fmt(obs, 'L')}, Lp = {_fmt(obs, 'Lp')}"
    outcome = description.get("outcome", "steady")
    if outcome != "steady":
        tail += f" — {outcome}: last accepted state"
    return f"{head}\n{tail}"


def profile_figure(snapshot: Snapshot, description: dict, *,
                   compare: Sequence[tuple[str, Snapshot]] | None = None,
                   boundary: SurfaceMesh | None = None, label: str | None = None) -> Figure:
    """Two panels after paper Fig. 3: the mid-plane profile and the cross-section at the widest point.

    Left: the (z, y) profile of the section x = 0 (closed: first point repeated) between the walls
    y = ±(half-width); right: the (x, y) section at the capsule's widest point inside the channel
    section. In simple shear (``description["geometry"] == "SimpleShear"``) the left panel is the
    shear plane z = 0 in (x, y), the right one the plane x = 0 in (z, y), with no walls.

    Parameters
    ----------
    snapshot
        The state to draw.
    description
        The run's description (``law``, ``geometry``, ``size_ratio``, ``capillary_number``, and
        ``width_over_depth`` for a rectangle).
    compare
        Other states to overlay, as (label, snapshot); a legend names each.
    boundary
        Channel boundary mesh, used for the walls when the description does not give them.
    label
        Legend label of ``snapshot`` (default: the description's law).
    """
    shear = description.get("geometry") == SHEAR
    section = channel_section(description, boundary)
    fig = Figure(figsize=(10.0, 4.2), layout="constrained")
    left, right = fig.subplots(1, 2, width_ratios=[1.6, 1.0])
    unit = "a" if shear else r"\ell"
    runs = [(label or str(description.get("law", "capsule")), snapshot), *(compare or [])]
    for i, (name, snap) in enumerate(runs):
        style = {"color": f"C{i}", "linewidth": 1.6 if i == 0 else 1.2, "label": name}
        main, cross = _main_section(snap, shear), _cross_section(snap, shear)
        if main is not None:
            left.plot(*_closed(main).T, **style)  # type: ignore[arg-type]
        if cross is not None:
            right.plot(*_closed(cross).T, **style)  # type: ignore[arg-type]
    if shear:
        left.set(xlabel="$x/a$", ylabel="$y/a$", title="shear plane z = 0")
        right.set(xlabel="$z/a$", ylabel="$y/a$", title="plane x = 0")
    else:
        _draw_walls(left, section)
        left.set(xlabel=rf"$z/{unit}$", ylabel=rf"$y/{unit}$", title="mid-plane x = 0")
        right.set(xlabel=rf"$x/{unit}$", ylabel=rf"$y/{unit}$", title="widest cross-section")
        if section is not None:
            right.add_patch(section.patch())
    for ax in (left, right):
        ax.set_aspect("equal", adjustable="box")  # "datalim" would override the walls' y limits
        ax.grid(True, alpha=0.3)
    if compare:
        left.legend(loc="upper right", fontsize="small")
    fig.suptitle(_title(snapshot, description, shear))
    return fig


def history_figure(times: Sequence[float], observables: Mapping[str, Sequence[float]], *,
                   time_label: str = r"$t V/\ell$") -> Figure:
    """Time histories of the observables of :data:`HISTORY_LABELS` present in ``observables``.

    One panel per present key, in the order of :data:`HISTORY_LABELS`, sharing the time axis; NaN
    entries (e.g. L when the mid-plane misses the shape) are gaps.

    Raises
    ------
    ParameterError
        When no known observable is given, or a series' length differs from ``times``.
    """
    keys = [k for k in HISTORY_LABELS if k in observables]
    if not keys:
        raise ParameterError(f"no observable to plot; known: {sorted(HISTORY_LABELS)}")
    t = np.asarray(times, dtype=float)
    for k in keys:
        if len(observables[k]) != len(t):
            raise ParameterError(f"{k!r} has {len(observables[k])} values for {len(t)} times")
    fig = Figure(figsize=(7.0, 1.6 + 1.5 * len(keys)), layout="constrained")
    axes = fig.subplots(len(keys), 1, sharex=True, squeeze=False)[:, 0]
    for ax, k in zip(axes, keys, strict=True):
        ax.plot(t, np.asarray(observables[k], dtype=float), marker=".", markersize=3, linewidth=1.2)
        ax.set_ylabel(HISTORY_LABELS[k])
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel(time_label)
    return fig


def save_figure(fig: Figure, path: str | Path, *, dpi: int = DPI) -> Path:
    """Write ``fig`` to ``path`` atomically (format from the suffix)."""
    path = Path(path)
    return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or None))


Frame = tuple[float, Array | None]
"""One animation frame: the time and the drawn section (k, 2), None where the plane misses."""


def _frame(snapshot: Snapshot, shear: bool) -> Frame:
    return snapshot.time, _main_section(snapshot, shear)


def _animate_frames(frames: Sequence[Frame], path: str | Path, *, description: dict,
                    section: ChannelSection | None, fps: int, dpi: int) -> Path:
    if not frames:
        raise ParameterError("no frames to animate")
    shear = description.get("geometry") == SHEAR
    drawn = [p for _, p in frames if p is not None]
    fig = Figure(figsize=(6.4, 3.2), layout="constrained")
    ax = fig.subplots()
    if drawn:
        lo, hi = np.min([p.min(axis=0) for p in drawn], axis=0), np.max([p.max(axis=0) for p in drawn], axis=0)
        pad = 0.1 * float(np.max(hi - lo))
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
    if shear:
        ax.set(xlabel="$x/a$", ylabel="$y/a$")
    else:
        _draw_walls(ax, section)
        ax.set(xlabel=r"$z/\ell$", ylabel=r"$y/\ell$")
    ax.set_aspect("equal", adjustable="box")
    ax.grid(True, alpha=0.3)
    (line,) = ax.plot([], [], color="C0", linewidth=1.6)
    name = description.get("law", "capsule")
    label = r"$\dot\gamma t$" if shear else r"$t V/\ell$"

    def write(tmp: Path) -> None:
        writer = PillowWriter(fps=fps)
        with writer.saving(fig, str(tmp), dpi):
            for t, polygon in frames:
                line.set_data(*(_closed(polygon).T if polygon is not None else ([], [])))
                ax.set_title(f"{name}: {label} = {t:.3f}")
                writer.grab_frame()

    return atomic_write(path, write)


def animate(snapshots: Sequence[Snapshot], path: str | Path, *, fps: int = 10,
            description: dict | None = None, boundary: SurfaceMesh | None = None, dpi: int = 100) -> Path:
    """GIF of the mid-plane profile over time, one frame per snapshot, walls drawn, time in the title.

    Parameters
    ----------
    snapshots
        States in time order.
    path
        Target GIF, written atomically.
    fps
        Frames per second.
    description, boundary
        The run's description and boundary mesh, for the walls (see :func:`channel_section`); a
        ``"SimpleShear"`` geometry animates the shear plane z = 0 instead. Without either, no wall.
    """
    description = description or {}
    shear = description.get("geometry") == SHEAR
    return _animate_frames([_frame(s, shear) for s in snapshots], path, description=description,
                           section=channel_section(description, boundary), fps=fps, dpi=dpi)


class FigureSet:
    """Sink writing ``profile.png``, ``history.png``, ``tension_3d.png`` and ``profile.gif``.

    Every snapshot's time and observables are kept for the history; the animation frames (the
    drawn section only, not the whole snapshot) are subsampled to at most :data:`MAX_FRAMES` + 1
    (the final state is always the last frame); the profile and the 3-D render show the last
    snapshot. All files are written on :meth:`close`, each atomically. A figure that fails is logged
    (ERROR, with the traceback) and left out of :attr:`files`; the others are still written, so that
    a figure problem does not lose the run.

    Parameters
    ----------
    folder
        Output folder (created).
    dpi
        Resolution of the PNG figures.
    max_frames
        Frames kept for the animation.
    fps
        Animation frame rate.

    Attributes
    ----------
    files
        What :meth:`close` wrote, by name (``"profile"``, ``"history"``, ``"tension_3d"``,
        ``"animation"``).
    """

    def __init__(self, folder: str | Path, *, dpi: int = DPI, max_frames: int = MAX_FRAMES,
                 fps: int = 10) -> None:
        if max_frames < 2:
            raise ParameterError(f"max_frames must be at least 2, got {max_frames!r}")
        self.folder, self.dpi, self.max_frames, self.fps = Path(folder), dpi, max_frames, fps
        self.files: dict[str, Path] = {}
        self.description: dict = {}
        self.boundary: SurfaceMesh | None = None
        self.times: list[float] = []
        self._observables: list[dict[str, float]] = []
        self._frames: list[Frame] = []
        self._stride = 1
        self._last: Snapshot | None = None

    @property
    def shear(self) -> bool:
        return self.description.get("geometry") == SHEAR

    def start(self, description: dict, boundary: SurfaceMesh | None) -> None:
        self.description, self.boundary = dict(description), boundary
        self.folder.mkdir(parents=True, exist_ok=True)

    def write(self, snapshot: Snapshot) -> None:
        index = len(self.times)
        self.times.append(snapshot.time)
        self._observables.append(dict(snapshot.observables))
        self._last = snapshot
        if index % self._stride == 0:
            self._frames.append(_frame(snapshot, self.shear))
            if len(self._frames) > self.max_frames:
                self._frames, self._stride = self._frames[::2], 2 * self._stride

    def observables(self) -> dict[str, list[float]]:
        """Each observable's history, NaN where a snapshot lacked it."""
        keys = dict.fromkeys(k for obs in self._observables for k in obs)
        return {k: [obs.get(k, math.nan) for obs in self._observables] for k in keys}

    def close(self, outcome: str | None = None) -> None:
        """Write every figure of the last snapshot; unless ``outcome`` is None or ``steady``, the
        titles say it (the last accepted state, not a steady shape)."""
        if outcome is not None:
            self.description["outcome"] = outcome
        if self._last is None:
            log.warning("FigureSet: no snapshot was written; no figure in %s", self.folder)
            return
        last = self._last
        frames = list(self._frames)
        if (len(self.times) - 1) % self._stride != 0:
            frames.append(_frame(last, self.shear))
        section = channel_section(self.description, self.boundary)
        time_label = r"$\dot\gamma t$" if self.shear else r"$t V/\ell$"
        jobs: dict[str, tuple[str, Callable[[Path], Path]]] = {
            "profile": ("profile.png", lambda p: save_figure(
                profile_figure(last, self.description, boundary=self.boundary), p, dpi=self.dpi)),
            "history": ("history.png", lambda p: save_figure(
                history_figure(self.times, self.observables(), time_label=time_label), p, dpi=self.dpi)),
            "tension_3d": ("tension_3d.png", lambda p: render_tension(last, p, boundary=self.boundary)),
            "animation": ("profile.gif", lambda p: _animate_frames(
                frames, p, description=self.description, section=section, fps=self.fps, dpi=100)),
        }
        for key, (name, job) in jobs.items():
            try:
                self.files[key] = job(self.folder / name)
            except Exception:
                log.exception("FigureSet: writing %s failed", self.folder / name)
        log.info("FigureSet: wrote %s", ", ".join(str(p) for p in self.files.values()))
