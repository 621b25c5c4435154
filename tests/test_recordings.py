"""Recordings: readers, metadata, segmentation against synthetic truth, bad input, the CLI verbs."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import h5py
import hdf5plugin
import imageio.v3 as iio
import numpy as np
import pytest
import tifffile
import yaml
from typer.testing import CliRunner

from capsulekit.charts import find_chart, shipped_charts
from capsulekit.cli import app
from capsulekit.recordings import (
    MetadataError,
    Microscope,
    Recording,
    RecordingError,
    SourceError,
    SteadyCapsule,
    compare_with_instrument,
    measure_file,
    measure_recording,
    read_recording,
    read_sidecar,
    render,
    resolve_metadata,
    write_synthetic,
    write_tables,
)
from capsulekit.recordings.synthetic import sidecar
from capsulekit.recordings.writer import capsule_columns

LENGTH_TOLERANCE_UM = 1.0  # L, L_a, a_app (issue 15)
PARACHUTE_TOLERANCE_UM = 1.5  # L_p
PERIMETER_TOLERANCE = 0.02  # relative
VELOCITY_TOLERANCE = 0.02  # relative
COVERAGE = 2.0  # errors within this many stated standard deviations

SMALL = {"rows": 160, "cols": 768}


@pytest.fixture(autouse=True)
def _quiet_home(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("MESA_SHADER_CACHE_DIR", str(tmp_path / "mesa"))


@pytest.fixture(scope="module")
def charts():
    return shipped_charts()


def _capsule(charts, law: str, a: float, ca: float) -> SteadyCapsule:
    return SteadyCapsule.from_chart(find_chart(charts, law=law, geometry="circular"), a, ca)


def _recording(frames: np.ndarray) -> Recording:
    return Recording(frames=frames, source=Path("synthetic"), file_metadata={})


@pytest.mark.parametrize(("law", "a", "ca", "blur", "noise"), [
    ("nh", 1.0, 0.03, 0.7, 2.0),   # slug, sharp and clean
    ("sk", 1.15, 0.3, 2.0, 8.0),   # deep parachute, blurred and noisy
])
def test_synthetic_recording_is_measured_within_the_tolerances(charts, law, a, ca, blur, noise):
    frames, truth = render(_capsule(charts, law, a, ca), frames=16,
                           microscope=Microscope(blur_px=blur, noise=noise, **SMALL))
    m = measure_recording(_recording(frames), resolve_metadata({}, sidecar(truth)))
    assert len(m.capsules) == 1 and m.summary["walls"]["found"]
    row = m.capsules[0]
    assert row["frames_used"] == 16
    for column, tol in [("L_um", LENGTH_TOLERANCE_UM), ("La_um", LENGTH_TOLERANCE_UM),
                        ("a_app_um", LENGTH_TOLERANCE_UM), ("Lp_um", PARACHUTE_TOLERANCE_UM),
                        ("perimeter_um", PERIMETER_TOLERANCE * truth["perimeter_um"]),
                        ("vo_mm_s", VELOCITY_TOLERANCE * truth["vo_mm_s"])]:
        error = row[column] - truth[column]
        assert abs(error) < tol, (column, error)
        assert abs(error) <= COVERAGE * row[f"{column}_err"] + 1e-6, (column, error, row[f"{column}_err"])
    zy = m.contours[0]
    assert abs(zy[:, 1].max() + zy[:, 1].min()) < 0.5  # axis-centred
    assert np.ptp(zy[:, 0]) == pytest.approx(row["L_um"], abs=0.5)


def test_tracking_two_capsules_and_a_right_to_left_recording(charts):
    capsule = _capsule(charts, "nh", 1.0, 0.03)
    mic = Microscope(noise=0.0, **SMALL)
    first, truth = render(capsule, frames=12, microscope=mic, start_um=30.0, frame_rate_hz=140.0)
    second, _ = render(capsule, frames=12, microscope=mic, start_um=200.0, frame_rate_hz=140.0)
    noise = np.random.default_rng(1).normal(0.0, 2.0, first.shape)
    both = np.clip(np.minimum(first, second) + noise, 0, 255).astype(np.uint8)[..., ::-1]  # flowing leftwards
    meta = {**sidecar(truth), "frame_rate_hz": 140.0, "flow_direction": "right-to-left"}
    m = measure_recording(_recording(both), resolve_metadata({}, meta))
    assert len(m.capsules) == 2
    for row in m.capsules:
        assert row["vo_mm_s"] == pytest.approx(truth["vo_mm_s"], rel=VELOCITY_TOLERANCE)
        assert row["L_um"] == pytest.approx(truth["L_um"], abs=LENGTH_TOLERANCE_UM)


def test_capsule_leaving_the_field_is_rejected_in_those_frames_only(charts):
    frames, truth = render(_capsule(charts, "nh", 1.0, 0.03), frames=14, start_um=40.0,
                           frame_rate_hz=45.0, microscope=Microscope(**SMALL))
    m = measure_recording(_recording(frames), resolve_metadata({}, sidecar(truth)))
    reasons = [r["reason"] for r in m.frames]
    assert "touches the field edge" in reasons
    assert m.summary["rejections"]["touches the field edge"] >= 1
    assert 3 <= m.capsules[0]["frames_used"] < 14
    assert m.capsules[0]["L_um"] == pytest.approx(truth["L_um"], abs=LENGTH_TOLERANCE_UM)


def test_no_capsule_is_a_reported_outcome():
    rng = np.random.default_rng(0)
    frames = np.clip(150 + rng.normal(0, 3, (6, 100, 200)), 0, 255).astype(np.uint8)
    meta = {"pixel_size_um": 0.5, "frame_rate_hz": 100, "channel_width_um": 30, "channel_depth_um": 30,
            "viscosity_Pa_s": 0.1}
    m = measure_recording(_recording(frames), resolve_metadata({}, meta))
    assert m.capsules == [] and m.summary["capsules_found"] == 0


def test_tiff_stack_png_folder_and_video_read_the_same_frames(tmp_path):
    frames = np.random.default_rng(0).integers(0, 255, (3, 40, 64), dtype=np.uint8)
    tifffile.imwrite(tmp_path / "stack.tif", frames, photometric="minisblack")
    folder = tmp_path / "pngs"
    folder.mkdir()
    for i, f in enumerate(frames):
        iio.imwrite(folder / f"f{i:03d}.png", f)
    np.testing.assert_array_equal(read_recording(tmp_path / "stack.tif").frames, frames)
    np.testing.assert_array_equal(read_recording(folder).frames, frames)
    rgb = np.repeat(frames[0][..., None], 3, axis=2)
    iio.imwrite(tmp_path / "one.png", rgb)
    np.testing.assert_allclose(read_recording(tmp_path / "one.png").frames[0], frames[0])
    movie = np.zeros((3, 48, 64), dtype=np.uint8)
    movie[:, 10:30, 20:40] = 200
    iio.imwrite(tmp_path / "movie.avi", movie, fps=25, extension=".avi")
    video = read_recording(tmp_path / "movie.avi")  # lossy: the shape and the frame rate are exact
    assert video.frames.shape == movie.shape and video.file_metadata == {"frame_rate_hz": 25.0}
    assert abs(float(video.frames[:, 20, 30].mean()) - 200) < 20


def _tiny_rtdc(path: Path, *, pixel: float = 0.34) -> None:
    rng = np.random.default_rng(2)
    rows, cols = np.mgrid[0:80, 0:250]
    bg = np.full((3, 80, 250), 120, dtype=np.uint8)
    images, masks = [], []
    for k, (c0, radius) in enumerate([(60, 12), (130, 9), (190, 15)]):
        inside = (rows - 40) ** 2 + ((cols - c0) / (1.0 + 0.1 * k)) ** 2 < radius**2
        images.append(np.clip(120 - 40 * inside + rng.normal(0, 2, inside.shape), 0, 255).astype(np.uint8))
        masks.append(inside.astype(np.uint8) * 255)
    with h5py.File(path, "w") as h5:
        compress = hdf5plugin.Zstd()
        h5.create_dataset("events/image", data=np.array(images), chunks=(1, 80, 250), **compress)
        h5.create_dataset("events/image_bg", data=bg, chunks=(1, 80, 250), **compress)
        h5.create_dataset("events/mask", data=np.array(masks), chunks=(1, 80, 250), **compress)
        h5.create_dataset("events/time", data=np.array([0.0, 0.01, 0.02]))
        h5.attrs.update({"imaging:pixel size": pixel, "imaging:frame rate": 2000.0, "setup:channel width": 20.0,
                         "setup:flow rate": 0.16})


def test_rtdc_reader_metadata_and_comparison_with_masks(tmp_path):
    _tiny_rtdc(tmp_path / "tiny.rtdc")
    rec = read_recording(tmp_path / "tiny.rtdc")
    assert rec.events and rec.frames.shape == (3, 80, 250) and rec.masks is not None
    assert rec.file_metadata == pytest.approx({"pixel_size_um": 0.34, "frame_rate_hz": 2000.0,
                                               "channel_width_um": 20.0, "flow_rate_ul_min": 9.6})
    rows = compare_with_instrument(tmp_path / "tiny.rtdc")
    assert [r["event"] for r in rows] == [0, 1, 2]
    for r in rows:
        assert abs(r["area_diff_percent"]) < 8.0 and abs(r["length_diff_um"]) < 1.0, r
    _, m = measure_file(tmp_path / "tiny.rtdc", _sidecar(tmp_path, {"channel_depth_um": 20, "viscosity_Pa_s": 0.01}))
    assert [r["capsule"] for r in m.capsules] == [0, 1, 2]
    assert all(math.isnan(r["vo_mm_s"]) and r["frames_used"] == 1 for r in m.capsules)


def _sidecar(tmp_path: Path, data: dict, name: str = "meta.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if name.endswith(".yaml") else json.dumps(data))
    return path


GOOD = {"pixel_size_um": 0.425, "frame_rate_hz": 100, "channel_width_um": 40, "channel_depth_um": 40,
        "viscosity_Pa_s": 0.1}


@pytest.mark.parametrize(("data", "message"), [
    ({**GOOD, "pixel_size": 0.4}, "unknown key 'pixel_size' (did you mean 'pixel_size_um'?)"),
    ({**GOOD, "frame_rate_hz": "fast"}, "frame_rate_hz must be a number"),
    ({**GOOD, "viscosity_Pa_s": True}, "viscosity_Pa_s must be a number"),
    ({**GOOD, "channel_width_um": -4}, "channel_width_um must be a positive number"),
    ({**GOOD, "flow_direction": "upwards"}, "flow_direction must be one of"),
    ({**GOOD, "channel": "square", "channel_depth_um": 20}, "a square channel needs"),
    ({**GOOD, "channel": "circular", "channel_depth_um": 20}, "a circular channel has one diameter"),
])
def test_bad_sidecars_say_what_is_wrong(tmp_path, data, message):
    with pytest.raises(MetadataError, match=re.escape(message)):
        resolve_metadata({}, read_sidecar(_sidecar(tmp_path, data, "meta.json")))


def test_missing_contradictory_and_unreadable_metadata(tmp_path):
    with pytest.raises(MetadataError, match="lacks channel_depth_um, viscosity_Pa_s"):
        resolve_metadata({"pixel_size_um": 0.34, "frame_rate_hz": 2000, "channel_width_um": 20})
    with pytest.raises(MetadataError, match="contradictory pixel_size_um: .* says 0.34 but the metadata file says 0.5"):
        resolve_metadata({"pixel_size_um": 0.34}, {**GOOD, "pixel_size_um": 0.5})
    (tmp_path / "bad.yaml").write_text("pixel_size_um: [1, 2\n")
    with pytest.raises(MetadataError, match="not valid YAML"):
        read_sidecar(tmp_path / "bad.yaml")
    with pytest.raises(MetadataError, match="cannot read the metadata file"):
        read_sidecar(tmp_path / "absent.yaml")
    md = resolve_metadata({}, {**GOOD, "channel_depth_um": 10})
    assert md.channel == "rectangular" and md.ell_um == pytest.approx(10.0)


def test_walls_that_contradict_the_channel_width(charts):
    frames, truth = render(_capsule(charts, "nh", 1.0, 0.03), frames=6, microscope=Microscope(**SMALL))
    with pytest.raises(MetadataError, match="walls in view are 40 µm apart but channel_width_um is 60"):
        measure_recording(_recording(frames), resolve_metadata({}, {**sidecar(truth), "channel_width_um": 60,
                                                                     "channel_depth_um": 60}))


def test_bad_recordings_raise_clear_errors(tmp_path):
    with pytest.raises(RecordingError, match="no such recording"):
        read_recording(tmp_path / "nothing.tif")
    (tmp_path / "garbage.tif").write_bytes(b"not a tiff at all")
    with pytest.raises(RecordingError, match="cannot read the TIFF file"):
        read_recording(tmp_path / "garbage.tif")
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(RecordingError, match="unknown recording kind '.txt'"):
        read_recording(tmp_path / "notes.txt")
    (tmp_path / "empty").mkdir()
    with pytest.raises(RecordingError, match="holds no frames"):
        read_recording(tmp_path / "empty")
    tifffile.imwrite(tmp_path / "blank.tif", np.full((4, 30, 30), 7, dtype=np.uint8), photometric="minisblack")
    with pytest.raises(RecordingError, match="every frame is blank"):
        read_recording(tmp_path / "blank.tif")
    with h5py.File(tmp_path / "other.rtdc", "w") as h5:
        h5["events/deform"] = np.zeros(3)
    with pytest.raises(RecordingError, match="without events/image"):
        read_recording(tmp_path / "other.rtdc")


def test_cli_render_then_measure_writes_what_infer_reads(tmp_path):
    runner = CliRunner()
    src = tmp_path / "render"
    result = runner.invoke(app, ["render", "chart", "--law", "sk", "--size-ratio", "1.0", "--ca", "0.1",
                                 "--frames", "8", "--rows", "160", "--cols", "512", "--out", str(src)])
    assert result.exit_code == 0, result.output
    manifest = json.loads((src / "manifest.json").read_text())
    out = tmp_path / "measured"
    result = runner.invoke(app, ["measure", str(src / "frames.tif"), "--meta", str(src / "meta.yaml"),
                                 "--out", str(out)])
    assert result.exit_code == 0, result.output
    header = (out / "measurements.csv").read_text().splitlines()[0].split(",")
    assert header == ["capsule", "channel", "ell_um", "mu_Pa_s", "L_um", "L_um_err", "La_um", "La_um_err", "Lp_um",
                      "Lp_um_err", "S_um2", "S_um2_err", "a_app_um", "a_app_um_err", "perimeter_um",
                      "perimeter_um_err", "vo_mm_s", "vo_mm_s_err", "frames_used"]
    values = dict(zip(header, (out / "measurements.csv").read_text().splitlines()[1].split(","), strict=True))
    assert float(values["L_um"]) == pytest.approx(manifest["L_um"], abs=LENGTH_TOLERANCE_UM)
    assert (out / "contours" / "0.csv").read_text().startswith("z_um,y_um\n")
    assert (out / "recording.rrd").stat().st_size > 0 and list((out / "overlays").glob("*.png"))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["capsules_measured"] == 1 and summary["frames_used"] == 8
    again = runner.invoke(app, ["measure", str(src / "frames.tif"), "--meta", str(src / "meta.yaml"),
                                "--out", str(out)])
    assert again.exit_code == 2 and "--overwrite" in again.output


def test_cli_errors_are_one_line_and_exit_2(tmp_path):
    runner = CliRunner()
    tifffile.imwrite(tmp_path / "f.tif", np.random.default_rng(0).integers(0, 255, (3, 30, 40), dtype=np.uint8),
                     photometric="minisblack")
    result = runner.invoke(app, ["measure", str(tmp_path / "f.tif"), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert "lacks pixel_size_um" in result.output and "Traceback" not in result.output
    result = runner.invoke(app, ["measure", str(tmp_path / "missing.avi"), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "no such recording" in result.output
    result = runner.invoke(app, ["render", str(tmp_path), "--out", str(tmp_path / "r")])
    assert result.exit_code == 2 and "not a simulation output folder" in result.output
    result = runner.invoke(app, ["measure", str(tmp_path / "f.tif"), "--edge", "inner", "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "edge must be one of membrane, outer" in result.output


def test_cli_no_capsule_exits_3(tmp_path):
    frames = np.clip(150 + np.random.default_rng(0).normal(0, 3, (5, 80, 160)), 0, 255).astype(np.uint8)
    tifffile.imwrite(tmp_path / "empty.tif", frames, photometric="minisblack")
    meta = _sidecar(tmp_path, GOOD)
    result = CliRunner().invoke(app, ["measure", str(tmp_path / "empty.tif"), "--meta", str(meta),
                                      "--out", str(tmp_path / "o"), "--no-rerun", "--no-overlays"])
    assert result.exit_code == 3 and "no capsule measured" in result.output


def test_tables_round_trip_through_csv(charts, tmp_path):
    frames, truth = render(_capsule(charts, "nh", 1.1, 0.05), frames=6, microscope=Microscope(**SMALL))
    m = measure_recording(_recording(frames), resolve_metadata({}, {**sidecar(truth), "flow_rate_ul_min": 2.0}))
    write_tables(m, tmp_path)
    lines = (tmp_path / "measurements.csv").read_text().splitlines()
    assert lines[0].split(",") == capsule_columns(m) and "flow_rate_ul_min" in lines[0]
    assert len(lines) == 2
    assert len((tmp_path / "frames.csv").read_text().splitlines()) == 7
    paths = write_synthetic(frames, truth, tmp_path / "synthetic")
    assert read_recording(paths[0]).frames.shape == frames.shape


def test_sections_off_the_mid_plane_and_a_depth_of_field(charts):
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    sphere = SteadyCapsule(profile=np.stack([np.cos(t), np.sin(t)], axis=1), vo_over_V=1.0, channel="circular")
    section = sphere.section(0.6)
    assert np.abs(section[:, 1]).max() == pytest.approx(0.8, abs=0.01)  # √(1 − 0.6²)
    with pytest.raises(SourceError, match="needs the 3D shape"):
        SteadyCapsule(profile=sphere.profile, vo_over_V=1.0, channel="square").section(0.1)
    frames, truth = render(_capsule(charts, "nh", 1.0, 0.03), frames=8,
                           microscope=Microscope(depth_of_field_um=4.0, focal_slices=3, **SMALL))
    m = measure_recording(_recording(frames), resolve_metadata({}, sidecar(truth)))
    assert m.capsules[0]["L_um"] == pytest.approx(truth["L_um"], abs=LENGTH_TOLERANCE_UM)


def test_render_from_a_simulation_folder(tmp_path):
    import pyvista as pv

    import capsulekit as ck

    mesh = ck.icosphere(3)
    points = mesh.points * np.array([0.8, 0.8, 1.2])  # a prolate capsule along the flow, over ℓ
    folder = tmp_path / "run"
    (folder / "vtk").mkdir(parents=True)
    faces = np.hstack([np.full((len(mesh.triangles), 1), 3), mesh.triangles]).ravel()
    pv.PolyData(points, faces).save(folder / "vtk" / "capsule_00003.vtp")
    summary = {"steady": True, "outcome": "steady", "geometry": "SquareChannel", "vo_over_V": 1.3,
               "law": "NeoHookean", "size_ratio": 0.95, "capillary_number": 0.05}
    (folder / "summary.json").write_text(json.dumps(summary))
    capsule = SteadyCapsule.from_simulation(folder)
    assert capsule.channel == "square" and np.ptp(capsule.profile[:, 0]) == pytest.approx(2.4, abs=0.02)
    assert np.abs(capsule.section(0.4)[:, 1]).max() < 0.8
    frames, truth = render(capsule, frames=4, microscope=Microscope(**SMALL))
    assert frames.shape == (4, 160, 768) and truth["L_um"] == pytest.approx(48.0, abs=0.5)
    assert truth["shear_modulus_N_m"] == pytest.approx(0.1 * 1e-3 / 0.05)
    (folder / "summary.json").write_text(json.dumps({**summary, "steady": False, "outcome": "max-time"}))
    with pytest.raises(SourceError, match="did not end steady"):
        SteadyCapsule.from_simulation(folder)
