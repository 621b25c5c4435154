"""Figures of a run: profile and history figures, the 3-D tension render, the GIF and the FigureSet sink."""

import ctypes.util
import os
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

import capsulekit as ck
from capsulekit.fem import reference_configuration
from capsulekit.flow import CapsuleFlow
from capsulekit.output import rendering, take_snapshot
from capsulekit.output.figures import (
    FigureSet,
    animate,
    channel_section,
    history_figure,
    profile_figure,
    save_figure,
)
from capsulekit.output.rendering import render_tension

DESCRIPTION = {"law": "NeoHookean", "geometry": "SquareChannel", "size_ratio": 0.8, "capillary_number": 0.1,
               "nodes": 162}
MIN_COLOURS = 10  # a blank or single-colour image has 1


@pytest.fixture(autouse=True)
def _mesa_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("MESA_SHADER_CACHE_DIR", str(tmp_path_factory.mktemp("mesa")))


def _snapshots(geometry=None, radius=0.8, count=3):
    """Spheroids stretched along z by 1, 1.15, 1.3, ... (a wall-free flow: cheap); square channel by default."""
    geometry = geometry or ck.SquareChannel()
    sphere = ck.icosphere(2, radius)
    flow = CapsuleFlow(law=ck.NeoHookean(), reference=reference_configuration(sphere), triangles=sphere.triangles,
                       undisturbed=geometry, capillary_number=0.1, wall=None, comoving=geometry.bounded)
    return [take_snapshot(flow, 0.1 * i, sphere.with_points(sphere.points * [1, 1, 1 + 0.15 * i]),
                          size_ratio=radius, initial_volume=sphere.volume) for i in range(count)]


@pytest.fixture(scope="module")
def snapshots():
    return _snapshots()


@pytest.fixture(scope="module")
def boundary():
    return ck.SquareChannel().boundary_mesh(element_size=0.5, half_length=2.0)


def _colours(path):
    image = Image.open(path).convert("RGB")
    return image, len(np.unique(np.asarray(image).reshape(-1, 3), axis=0))


def test_profile_figure_draws_the_snapshot_profile_between_the_walls(snapshots, tmp_path):
    snap = snapshots[-1]
    fig = profile_figure(snap, DESCRIPTION, compare=[("sphere", snapshots[0])])
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    left, right = fig.axes
    profile = snap.profile()
    curves = [line.get_xydata() for line in left.lines]
    assert any(len(c) == len(profile) + 1 and np.allclose(c[:-1], profile) and np.allclose(c[-1], c[0])
               for c in curves)  # the closed profile
    walls = [c for c in curves if len(c) == 2 and np.allclose(c[:, 1], c[0, 1])]
    assert sorted(c[0, 1] for c in walls) == [-1.0, 1.0]  # y = ±ℓ
    assert [t.get_text() for t in left.get_legend().get_texts()] == ["NeoHookean", "sphere"]
    assert len(right.patches) == 1  # the square section
    assert "L = " in fig.get_suptitle() and "Ca = 0.1" in fig.get_suptitle()
    path = save_figure(fig, tmp_path / "profile.png", dpi=50)
    image, colours = _colours(path)
    assert image.size == (500, 210) and colours > MIN_COLOURS  # figsize (10, 4.2) at 50 dpi


def test_profile_figure_in_simple_shear_shows_the_shear_plane_without_walls():
    snap = _snapshots(ck.SimpleShear(), radius=1.0, count=2)[-1]
    fig = profile_figure(snap, {"law": "Skalak", "geometry": "SimpleShear", "size_ratio": 1.0,
                                "capillary_number": 0.2})
    left, right = fig.axes
    (curve,) = [line.get_xydata() for line in left.lines]  # no wall lines
    assert np.ptp(curve[:, 0]) == pytest.approx(2.0, rel=1e-9) and np.ptp(curve[:, 1]) == pytest.approx(2.0, rel=1e-9)
    assert not right.patches and "D12" in fig.get_suptitle()


def test_channel_sections_from_the_description_and_from_the_boundary():
    assert channel_section({"geometry": "SimpleShear"}) is None
    circle = channel_section({"geometry": "CircularChannel"})
    assert circle.round and circle.half_width == 1.0
    rect = channel_section({"geometry": "RectangularChannel", "width_over_depth": 4.0})
    assert (rect.half_depth, rect.half_width) == pytest.approx((0.5, 2.0))  # W h = 4 ℓ²
    from_mesh = channel_section({}, ck.RectangularChannel(width=4.0, depth=1.0).boundary_mesh(
        element_size=0.5, half_length=1.0))
    assert (from_mesh.half_depth, from_mesh.half_width, from_mesh.round) == (0.5, 2.0, False)
    disk = channel_section({}, ck.CircularChannel().boundary_mesh(element_size=0.5, half_length=1.0))
    assert disk.round and disk.half_width == pytest.approx(1.0)


def test_history_figure_has_one_axes_per_present_observable(tmp_path):
    times = [0.0, 0.1, 0.2]
    fig = history_figure(times, {"L": [1.6, 1.8, np.nan], "area": [1.0, 1.01, 1.02], "unknown": [0, 0, 0]})
    assert [ax.get_ylabel() for ax in fig.axes] == [r"$L/\ell$", r"$A/4\pi a^2$"]
    assert np.allclose(fig.axes[1].lines[0].get_xdata(), times)
    _, colours = _colours(save_figure(fig, tmp_path / "history.png"))
    assert colours > MIN_COLOURS
    with pytest.raises(ck.ParameterError):
        history_figure(times, {"L": [1.0]})
    with pytest.raises(ck.ParameterError):
        history_figure(times, {"La": [1.0, 1.0, 1.0]})


def test_render_tension_colours_the_capsule(snapshots, boundary, tmp_path):
    path = render_tension(snapshots[-1], tmp_path / "tension.png", boundary=boundary, window_size=(320, 240))
    image, colours = _colours(path)
    assert image.size == (320, 240) and colours > MIN_COLOURS
    rgb = np.asarray(image, dtype=int)
    saturated = (rgb.max(axis=2) - rgb.min(axis=2)) > 60  # viridis pixels, not the grey wall or white
    assert saturated.sum() > 0.02 * saturated.size
    assert [p.name for p in tmp_path.iterdir()] == ["tension.png"]  # no temporary file left


def test_headless_rendering_chooses_egl_only_where_nobody_else_chose(monkeypatch):
    monkeypatch.setattr(rendering.ctypes.util, "find_library", lambda name: "libEGL.so.1")
    assert rendering.choose_headless_window(env := {}) == "vtkEGLRenderWindow" == env[rendering.OPENGL_WINDOW_VARIABLE]
    assert rendering.choose_headless_window(env := {"DISPLAY": ":0"}) is None and env == {"DISPLAY": ":0"}
    assert rendering.choose_headless_window(env := {"WAYLAND_DISPLAY": "w"}) is None and len(env) == 1
    mine = {rendering.OPENGL_WINDOW_VARIABLE: "vtkOSOpenGLRenderWindow"}
    assert rendering.choose_headless_window(mine) == "vtkOSOpenGLRenderWindow" and len(mine) == 1
    monkeypatch.setattr(rendering.ctypes.util, "find_library", lambda name: None)
    assert rendering.choose_headless_window(env := {}) is None and env == {}


def test_rendering_without_a_display_prints_no_x_server_warning(tmp_path):
    """In a fresh process with no display (as ``make demo`` on these machines), the render is written
    and, where EGL is installed, VTK never tries X (whose failure it reports on stderr)."""
    script = ("import sys; import capsulekit as ck; from capsulekit.fem import reference_configuration; "
              "from capsulekit.flow import CapsuleFlow; from capsulekit.output import take_snapshot; "
              "from capsulekit.output.rendering import render_tension; m = ck.icosphere(1, 0.8); g = ck.SquareChannel(); "
              "flow = CapsuleFlow(law=ck.NeoHookean(), reference=reference_configuration(m), triangles=m.triangles, "
              "undisturbed=g, capillary_number=0.1, wall=None, comoving=True); "
              "render_tension(take_snapshot(flow, 0.0, m, size_ratio=0.8, initial_volume=m.volume), sys.argv[1], "
              "window_size=(64, 48))")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", rendering.OPENGL_WINDOW_VARIABLE)}
    done = subprocess.run([sys.executable, "-c", script, str(tmp_path / "t.png")], check=False, env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "t.png").stat().st_size > 0
    if ctypes.util.find_library("EGL") is not None:
        assert "bad X server" not in done.stderr


def test_animation_has_one_frame_per_snapshot(snapshots, tmp_path):
    path = animate(snapshots, tmp_path / "profile.gif", fps=5, description=DESCRIPTION, dpi=40)
    with Image.open(path) as gif:
        assert gif.format == "GIF" and gif.n_frames == len(snapshots)


def test_a_failed_write_leaves_no_file_under_the_final_name(snapshots, tmp_path, monkeypatch):
    fig = profile_figure(snapshots[0], DESCRIPTION)

    savefig = Figure.savefig

    def broken_savefig(self, fname, **kwargs):  # files fail half-way; in-memory frames (the GIF) work
        if not isinstance(fname, str | os.PathLike):
            return savefig(self, fname, **kwargs)
        with open(fname, "wb") as f:
            f.write(b"\x89PNG half")
        raise OSError("disk full")

    monkeypatch.setattr(Figure, "savefig", broken_savefig)
    with pytest.raises(OSError, match="disk full"):
        save_figure(fig, tmp_path / "profile.png")
    assert list(tmp_path.iterdir()) == []
    sink = FigureSet(tmp_path / "set")  # a sink logs the failure, writes the rest and lists what it wrote
    sink.start(DESCRIPTION, None)
    sink.write(snapshots[0])
    sink.close()
    assert "profile" not in sink.files and "history" not in sink.files
    assert sorted(p.name for p in (tmp_path / "set").iterdir()) == ["profile.gif", "tension_3d.png"]


def test_figure_set_subsamples_the_animation_and_keeps_the_final_state(boundary, tmp_path):
    sink = FigureSet(tmp_path, max_frames=2)
    sink.start(DESCRIPTION, boundary)
    for snap in _snapshots(count=4):
        sink.write(snap)
    assert len(sink.times) == 4 and [t for t, _ in sink._frames] == [0.0, 0.2]  # stride 2
    sink.close()
    assert set(sink.files) == {"profile", "history", "tension_3d", "animation"}
    with Image.open(sink.files["animation"]) as gif:
        assert gif.n_frames == 3  # frames 0 and 2, then the final state
    with Image.open(sink.files["profile"]) as png:
        assert png.size == (1200, 504)  # 120 dpi
    assert sorted(p.name for p in tmp_path.iterdir()) == ["history.png", "profile.gif", "profile.png",
                                                         "tension_3d.png"]


def test_a_shear_run_writes_all_four_figures(tmp_path):
    criteria = ck.StopCriteria(min_time=0.0, max_time=0.3, speed_tolerance=None, area_tolerance=1e-12)
    sim = ck.Simulation(law=ck.NeoHookean(), flow=ck.SimpleShear(), size_ratio=1.0, capillary_number=0.1,
                        nodes=162, criteria=criteria)
    sink = FigureSet(tmp_path)
    sim.run(outputs=[sink], save_interval=0.1)
    assert set(sink.files) == {"profile", "history", "tension_3d", "animation"}
    assert all(p.is_file() and p.parent == tmp_path for p in sink.files.values())
    assert len(sink.times) >= 4 and "D12" in sink.observables()
    for key in ("profile", "history", "tension_3d"):
        assert _colours(sink.files[key])[1] > MIN_COLOURS
