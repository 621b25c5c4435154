"""Reading recordings: a folder of frames, a multi-page TIFF, a video, or an RT-DC file.

Every reader returns a :class:`Recording`: grey frames ``(n, rows, cols)``, the metadata the file
holds under the sidecar's key names (:mod:`capsulekit.recordings.metadata`), and what else the file
carries. The readers are a dict from a file suffix to a function (:data:`READERS`); a folder is read
as a folder of frames. Libraries do the decoding: imageio (PNG, videos through its pyav or ffmpeg
plugins), tifffile (TIFF stacks), h5py with hdf5plugin's compression filters (RT-DC).

RT-DC (real-time deformability cytometry, the HDF5 layout dclab reads): ``events/image`` ``(n, rows,
cols)`` one cropped frame per event, optional ``events/image_bg`` (the instrument's background of each
event) and ``events/mask`` (its binary mask), ``events/time`` [s]; each event is one capsule whose id is
the event index. File attributes ``imaging:pixel size`` [µm], ``imaging:frame rate`` [Hz], ``setup:channel
width`` [µm] and ``setup:flow rate`` [µl/s] become ``pixel_size_um``, ``frame_rate_hz``,
``channel_width_um`` and ``flow_rate_ul_min``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from capsulekit._typing import Array
from capsulekit.errors import CapsulekitError

IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".bmp", ".jpg", ".jpeg")
"""Frame files a folder recording is made of (sorted by name)."""


class RecordingError(CapsulekitError, ValueError):
    """A recording cannot be read or holds no usable frames."""


@dataclass(frozen=True, eq=False)
class Recording:
    """Frames as read from a file, before any measurement.

    Attributes
    ----------
    frames
        Grey frames ``(n, rows, cols)``, the file's dtype (uint8, uint16) or float.
    source
        Where they came from.
    file_metadata
        What the file says, under the sidecar's key names (``pixel_size_um``, ...).
    times_s
        Time of each frame ``(n,)`` [s] when the file records it, else None (frames at the frame rate).
    backgrounds
        A background image per frame ``(n, rows, cols)`` when the file has them, else None.
    masks
        The instrument's binary mask per frame ``(n, rows, cols)`` bool, else None.
    events
        True when every frame is an independent capsule (RT-DC events), False for a movie.
    """

    frames: np.ndarray
    source: Path
    file_metadata: dict[str, Any]
    times_s: Array | None = None
    backgrounds: np.ndarray | None = None
    masks: np.ndarray | None = None
    events: bool = False


def _grey(image: np.ndarray, name: str) -> np.ndarray:
    """A frame as one grey channel: colour (rows, cols, 3|4) averaged over its colour channels."""
    if image.ndim == 3 and image.shape[-1] in (3, 4):
        return image[..., :3].mean(axis=-1)
    if image.ndim != 2:
        raise RecordingError(f"{name}: expected a grey or colour image, got an array of shape {image.shape}")
    return image


def _stack(frames: list[np.ndarray], source: Path) -> np.ndarray:
    shapes = {f.shape for f in frames}
    if len(shapes) > 1:
        raise RecordingError(f"{source}: the frames differ in size ({', '.join(map(str, sorted(shapes)))})")
    return np.stack(frames)


def read_folder(path: Path) -> Recording:
    """A folder of PNG/TIFF frames, in the order of their names."""
    import imageio.v3 as iio

    files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise RecordingError(f"{path} holds no frames ({', '.join(IMAGE_SUFFIXES)} files)")
    frames = []
    for f in files:
        try:
            frames.append(_grey(np.asarray(iio.imread(f)), str(f)))
        except (OSError, ValueError) as err:
            raise RecordingError(f"cannot read the frame {f}: {err}") from None
    return Recording(frames=_stack(frames, path), source=path, file_metadata={})


def read_image(path: Path) -> Recording:
    """A single PNG (or other image) frame."""
    import imageio.v3 as iio

    try:
        frame = _grey(np.asarray(iio.imread(path)), str(path))
    except (OSError, ValueError) as err:
        raise RecordingError(f"cannot read {path}: {err}") from None
    return Recording(frames=frame[None], source=path, file_metadata={})


def read_tiff(path: Path) -> Recording:
    """A TIFF file: one frame or a multi-page stack."""
    import tifffile

    try:
        data = np.asarray(tifffile.imread(path))
    except (OSError, ValueError, tifffile.TiffFileError) as err:
        raise RecordingError(f"cannot read the TIFF file {path}: {err}") from None
    if data.ndim == 2 or (data.ndim == 3 and data.shape[-1] in (3, 4) and data.shape[0] > 4):
        data = data[None]
    frames = [_grey(f, str(path)) for f in data] if data.ndim == 4 else list(data)
    return Recording(frames=_stack(frames, path), source=path, file_metadata={})


def read_video(path: Path) -> Recording:
    """An AVI or MP4 video, through imageio's pyav or ffmpeg plugin; the frame rate from the file."""
    import imageio.v3 as iio

    try:
        frames = [_grey(np.asarray(f), str(path)) for f in iio.imiter(path)]
        meta = iio.immeta(path)
    except ImportError as err:
        raise RecordingError(f"reading {path.suffix} videos needs a video backend: pip install imageio-ffmpeg "
                             f"(or av) ({err})") from None
    except (OSError, ValueError, RuntimeError) as err:
        raise RecordingError(f"cannot read the video {path}: {err}") from None
    if not frames:
        raise RecordingError(f"{path} holds no frames")
    fps = meta.get("fps")
    return Recording(frames=_stack(frames, path), source=path,
                     file_metadata={"frame_rate_hz": float(fps)} if fps and np.isfinite(fps) else {})


RTDC_ATTRIBUTES = {"imaging:pixel size": ("pixel_size_um", 1.0), "imaging:frame rate": ("frame_rate_hz", 1.0),
                   "setup:channel width": ("channel_width_um", 1.0), "setup:flow rate": ("flow_rate_ul_min", 60.0)}
"""RT-DC file attribute → (sidecar key, factor to its unit); the flow rate is stored in µl/s."""


def read_rtdc(path: Path) -> Recording:
    """An RT-DC file (HDF5): each event's image, background and mask; see the module docstring."""
    import h5py
    import hdf5plugin  # noqa: F401  (registers the compression filters the images may be stored with)

    try:
        with h5py.File(path, "r") as h5:
            if "events/image" not in h5:
                raise RecordingError(f"{path} is an HDF5 file without events/image: not an RT-DC recording "
                                     "with images")
            frames = np.asarray(h5["events/image"])
            backgrounds = np.asarray(h5["events/image_bg"]) if "events/image_bg" in h5 else None
            masks = np.asarray(h5["events/mask"]) > 0 if "events/mask" in h5 else None
            times = np.asarray(h5["events/time"], dtype=float) if "events/time" in h5 else None
            meta = {key: float(h5.attrs[attr]) * factor for attr, (key, factor) in RTDC_ATTRIBUTES.items()
                    if attr in h5.attrs}
    except OSError as err:
        raise RecordingError(f"cannot read {path} as an RT-DC (HDF5) file: {err}") from None
    if frames.ndim != 3:
        raise RecordingError(f"{path}: events/image has shape {frames.shape}, expected (events, rows, cols)")
    return Recording(frames=frames, source=path, file_metadata=meta, times_s=times, backgrounds=backgrounds,
                     masks=masks, events=True)


READERS: dict[str, Callable[[Path], Recording]] = {
    ".rtdc": read_rtdc, ".h5": read_rtdc, ".tif": read_tiff, ".tiff": read_tiff,
    ".avi": read_video, ".mp4": read_video, ".mov": read_video, ".mkv": read_video,
    ".png": read_image, ".bmp": read_image, ".jpg": read_image, ".jpeg": read_image,
}
"""File suffix → reader; a folder is read by :func:`read_folder`."""


def read_recording(path: str | Path) -> Recording:
    """Read a recording by its kind (a folder, or a file by its suffix, see :data:`READERS`).

    Raises
    ------
    RecordingError
        The path does not exist, its kind is unknown, it cannot be decoded, or it holds no frames or
        only blank ones.
    """
    path = Path(path)
    if not path.exists():
        raise RecordingError(f"no such recording: {path}")
    if path.is_dir():
        recording = read_folder(path)
    elif path.suffix.lower() in READERS:
        recording = READERS[path.suffix.lower()](path)
    else:
        raise RecordingError(f"unknown recording kind {path.suffix!r} ({path}); readable: a folder of frames "
                             f"or {', '.join(sorted(READERS))}")
    frames = recording.frames
    if frames.shape[0] == 0 or frames.size == 0:
        raise RecordingError(f"{path} holds no frames")
    if not np.issubdtype(frames.dtype, np.number) or frames.dtype == np.bool_:
        raise RecordingError(f"{path}: frames of type {frames.dtype} are not grey levels")
    if float(frames.max()) == float(frames.min()):
        raise RecordingError(f"{path}: every frame is blank (one grey level, {frames.flat[0]})")
    return recording
