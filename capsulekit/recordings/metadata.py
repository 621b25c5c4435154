"""What a recording's pixels mean: the sidecar file's schema, its validation, and its agreement with
the metadata the recording file holds itself.

A sidecar is a small YAML (or JSON) mapping next to the recording, e.g. ``run42.meta.yaml``::

    pixel_size_um: 0.425        # µm per pixel, > 0
    frame_rate_hz: 200          # frames per second, > 0
    channel_width_um: 40        # W, the channel's extent across the image, > 0
    channel_depth_um: 40        # h, along the optical axis, > 0 (a tube: its diameter, or leave out)
    viscosity_Pa_s: 0.1         # μ of the carrier fluid, > 0
    flow_rate_ul_min: 2.0       # optional, > 0
    flow_direction: left-to-right   # optional: left-to-right (default), right-to-left,
                                    # top-to-bottom, bottom-to-top
    channel: square             # optional: square, rectangular or circular

``left-to-right`` means the capsules move towards increasing image columns, ``top-to-bottom``
towards increasing rows. Without ``channel``, a channel with W = h is ``square`` and any other
``rectangular``; a ``circular`` channel (a tube) has W = h = its diameter, so ℓ = W/2 is its radius,
while in a square or rectangular one ℓ = √(W h)/2 (physics.md §1).

A key the recording file also holds (an RT-DC file's ``imaging:pixel size``, ``imaging:frame rate``,
``setup:channel width``, ``setup:flow rate``; a video's frame rate) may be left out of the sidecar; given
in both, the two must agree within :data:`AGREEMENT` or :class:`MetadataError` names the contradiction.
"""

from __future__ import annotations

import difflib
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import yaml

from capsulekit.errors import CapsulekitError

FLOW_DIRECTIONS = ("left-to-right", "right-to-left", "top-to-bottom", "bottom-to-top")
"""The values of ``flow_direction``: where the capsules go in the image."""

CHANNELS = ("square", "rectangular", "circular")
"""The values of ``channel``."""

REQUIRED = ("pixel_size_um", "frame_rate_hz", "channel_width_um", "channel_depth_um", "viscosity_Pa_s")
"""Keys every recording needs, from its file or its sidecar (``channel_depth_um`` not for a tube)."""

OPTIONAL_NUMBERS = ("flow_rate_ul_min",)
KEYS = (*REQUIRED, *OPTIONAL_NUMBERS, "flow_direction", "channel")
"""Every key a sidecar may hold."""

AGREEMENT = 0.01
"""Largest relative difference between a value in the recording file and the same key in the sidecar."""


class MetadataError(CapsulekitError, ValueError):
    """A sidecar is unreadable or invalid, metadata is missing, or file and sidecar contradict each other."""


@dataclass(frozen=True)
class RecordingMetadata:
    """The physical meaning of a recording's pixels and frames.

    Attributes
    ----------
    pixel_size_um
        Size of one pixel in the object plane [µm].
    frame_rate_hz
        Frames per second [1/s].
    channel_width_um, channel_depth_um
        W (across the image) and h (along the optical axis) [µm]; in a tube both are its diameter.
    viscosity_Pa_s
        μ of the carrier fluid [Pa s].
    flow_rate_ul_min
        Volumetric flow rate [µl/min], or None.
    flow_direction
        One of :data:`FLOW_DIRECTIONS`.
    channel
        One of :data:`CHANNELS`.
    """

    pixel_size_um: float
    frame_rate_hz: float
    channel_width_um: float
    channel_depth_um: float
    viscosity_Pa_s: float
    flow_rate_ul_min: float | None = None
    flow_direction: str = "left-to-right"
    channel: str = "square"

    @property
    def ell_um(self) -> float:
        """ℓ [µm]: the radius of a tube, √(W h)/2 otherwise (paper eq. 2)."""
        if self.channel == "circular":
            return self.channel_width_um / 2.0
        return math.sqrt(self.channel_width_um * self.channel_depth_um) / 2.0

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def read_sidecar(path: str | Path) -> dict[str, Any]:
    """The validated mapping of a sidecar file (YAML, or JSON by its ``.json`` suffix).

    Raises
    ------
    MetadataError
        Unreadable file, not a mapping, an unknown key, a wrong type, a non-positive number or a value
        outside its choices.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise MetadataError(f"cannot read the metadata file {path}: {err.strerror or err}") from None
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise MetadataError(f"{path} is not valid {'JSON' if path.suffix.lower() == '.json' else 'YAML'}: "
                            f"{first}") from None
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise MetadataError(f"{path} must hold a mapping of keys to values, not a {type(data).__name__}")
    return validate(data, source=str(path))


def validate(data: Mapping[str, Any], *, source: str = "metadata") -> dict[str, Any]:
    """``data`` checked against the schema (see the module docstring), numbers as floats.

    Raises
    ------
    MetadataError
        Naming the key and ``source``.
    """
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key not in KEYS:
            close = difflib.get_close_matches(str(key), KEYS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else f"; the keys are {', '.join(KEYS)}"
            raise MetadataError(f"{source}: unknown key {key!r}{hint}")
        if key in ("flow_direction", "channel"):
            choices = FLOW_DIRECTIONS if key == "flow_direction" else CHANNELS
            if value not in choices:
                raise MetadataError(f"{source}: {key} must be one of {', '.join(choices)}, got {value!r}")
            out[key] = value
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise MetadataError(f"{source}: {key} must be a number, got {value!r}")
        if not (math.isfinite(value) and value > 0):
            raise MetadataError(f"{source}: {key} must be a positive number, got {value!r}")
        out[key] = float(value)
    return out


def resolve(file_metadata: Mapping[str, Any], sidecar: Mapping[str, Any] | None = None, *,
            source: str = "the recording") -> RecordingMetadata:
    """The metadata of a recording: the file's own values completed by the sidecar's.

    Parameters
    ----------
    file_metadata
        What the recording file says, under the sidecar's key names (validated here too).
    sidecar
        The validated sidecar mapping (:func:`read_sidecar`), or None.
    source
        The recording's name, for the messages.

    Raises
    ------
    MetadataError
        A required key in neither, a value the file and the sidecar disagree on (by more than
        :data:`AGREEMENT`), or a tube whose depth is not its width.
    """
    own = validate(file_metadata, source=source)
    extra = dict(sidecar or {})
    for key in own.keys() & extra.keys():
        a, b = own[key], extra[key]
        if isinstance(a, float) and abs(a - b) > AGREEMENT * max(abs(a), abs(b)):
            raise MetadataError(f"contradictory {key}: {source} says {a:g} but the metadata file says {b:g}")
    merged = {**own, **extra}
    circular = merged.get("channel") == "circular"
    if circular and "channel_width_um" in merged:
        width = merged["channel_width_um"]
        depth = merged.setdefault("channel_depth_um", width)
        if abs(depth - width) > AGREEMENT * width:
            raise MetadataError(f"a circular channel has one diameter: channel_width_um {width:g} and "
                                f"channel_depth_um {depth:g} differ")
    missing = [k for k in REQUIRED if k not in merged]
    if missing:
        raise MetadataError(f"{source} lacks {', '.join(missing)}: give them in a metadata file "
                            f"(--meta FILE, YAML or JSON; docs/recordings.md lists its keys)")
    if "channel" not in merged:
        merged["channel"] = "square" if merged["channel_width_um"] == merged["channel_depth_um"] else "rectangular"
    elif merged["channel"] == "square" and merged["channel_width_um"] != merged["channel_depth_um"]:
        raise MetadataError(f"a square channel needs channel_width_um = channel_depth_um, got "
                            f"{merged['channel_width_um']:g} and {merged['channel_depth_um']:g}")
    return RecordingMetadata(**merged)
