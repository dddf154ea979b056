"""What was read from a script, as a ``legacy = true`` Profile and an ImportResult."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from balloon_cli import profile as profiles
from balloon_cli.errors import ProfileError
from balloon_cli.firmware.script_import.camera import GAIN_NAMES, read_camera
from balloon_cli.firmware.script_import.colour import read_colour
from balloon_cli.firmware.script_import.detection import read_detection
from balloon_cli.firmware.script_import.reader import Reader
from balloon_cli.firmware.script_import.source import parse_script, read_source

#: Every profile key the importer can read from a script (the seed's parameters).
KEYS = (
    "colour.mean", "colour.precision", "camera.framesize", "camera.fov_wide",
    "detector.grid_rows", "detector.grid_cols", "detector.sensitivity",
    "detector.threshold_factor", "detector.decay", "detector.close", "detector.open",
    "detector.pixels_threshold", "detector.area_threshold", "detector.merge",
    "detector.margin", "detector.aspect_min", "detector.aspect_max", "detector.solidity_min",
    "detector.elongation_max", "detector.near_radius", "detector.near_boost",
    "detector.lock_boost",
    "tracker.dt", "tracker.q", "tracker.r", "tracker.vel_alpha", "tracker.vel_decay",
    "tracker.pos_smooth_alpha", "tracker.max_cov_trace",
)
#: The keys a value is validated together with (threshold / sensitivity, aspect min <= max).
_PARTNERS = {
    "detector.threshold_factor": ("detector.sensitivity",),
    "detector.sensitivity": ("detector.threshold_factor",),
    "detector.aspect_min": ("detector.aspect_max",),
    "detector.aspect_max": ("detector.aspect_min",),
}


@dataclass(frozen=True)
class ImportResult:
    """What :func:`import_script` read from a script.

    Attributes:
        profile: the profile (``legacy = true``), with the values found and the seed's
            defaults for the rest.
        found: profile key (or script name, for values that are not importable, such as
            ``R_GAIN``) -> (value, where), where is ``"line N"`` with a note in brackets
            when the value is derived or is OpenMV's default for an omitted keyword.
        missing: profile keys the script does not define: they keep the seed's default.
        unresolved: (name, line, reason) of every value that was found but cannot be
            imported: not a literal, depends on one, invalid, or not expressible in a
            profile. Their keys keep the seed's default; nothing is guessed.
        notes: differences between the script and what ``legacy = true`` reproduces that
            no profile key can express (e.g. white-balance gains other than main.py's).
        script: the script's path, or ``<string>``.
    """

    profile: profiles.Profile
    found: dict[str, tuple[Any, str]] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)
    unresolved: list[tuple[str, int, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    script: str = "<string>"

    def to_dict(self) -> dict[str, Any]:
        """Plain data (what ``balloon profile import --json`` prints)."""
        return {
            "script": self.script,
            "name": self.profile.name,
            "legacy": bool(self.profile.profile.legacy),
            "found": {k: {"value": _plain(v), "where": w} for k, (v, w) in self.found.items()},
            "missing": list(self.missing),
            "unresolved": [{"name": n, "line": line, "reason": r}
                           for n, line, r in self.unresolved],
            "notes": list(self.notes),
        }


def _plain(value: Any) -> Any:
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


def import_script(path_or_text: str | os.PathLike[str], *,
                  name: str | None = None) -> ImportResult:
    """Read the seed's OpenMV script (``detection.py``) into a ``legacy = true`` profile.

    The script is parsed, never run (see the package docstring for what is read).

    Args:
        path_or_text: the script's path (a PathLike, or a str without a newline), or its
            text (a str holding a newline).
        name: the profile's name (default: the script file's stem, else ``imported``).

    Raises:
        ScriptImportError: the file cannot be read, is not Python (the message names the
            line of the syntax error), or holds no colour model (``GAUSSIAN_INFO``, or a
            mean and a precision) that can be read as literals.
        ProfileError: the values found do not form a valid profile together (e.g. a grid
            larger than the frame).
    """
    source, origin = read_source(path_or_text)
    reader = Reader(parse_script(source, origin), origin)
    colour = read_colour(reader)
    read_detection(reader)
    read_camera(reader)
    if name is None:
        name = Path(origin).stem if origin != "<string>" else "imported"
    profile = _build_profile(reader, name, colour)
    missing = [k for k in KEYS if k not in reader.found and k not in reader.tried]
    order = {k: i for i, k in enumerate(KEYS + GAIN_NAMES)}
    found = dict(sorted(reader.found.items(), key=lambda kv: order.get(kv[0], len(order))))
    return ImportResult(profile=profile, found=found, missing=missing,
                        unresolved=reader.unresolved, notes=reader.notes, script=origin)


def _build_profile(reader: Reader, name: str, colour: profiles.Colour) -> profiles.Profile:
    """The seed's legacy profile with the values read; one that fails validation (with
    its partners) keeps the default and is listed as unresolved."""
    values = reader.values
    base = profiles.Profile.new(name, legacy=True)
    sections: dict[str, Any] = {"camera": base.camera, "detector": base.detector,
                                "tracker": base.tracker}
    for key in list(values):
        section, attr = key.split(".")
        fields = {p.split(".")[1]: values[p] for p in _PARTNERS.get(key, ()) if p in values}
        fields[attr] = values[key]
        try:
            dataclasses.replace(sections[section], **fields)
        except ProfileError as exc:
            _value, where = reader.found.pop(key)
            reader.drop(key, int(where.split()[1]), exc.message, key)
            del values[key]
    for section in sections:
        fields = {k.split(".")[1]: v for k, v in values.items() if k.startswith(section + ".")}
        try:
            sections[section] = dataclasses.replace(sections[section], **fields)
        except ProfileError as exc:
            raise ProfileError(f"{reader.origin}: the script's [{section}] values do not form "
                               f"a valid profile: {exc.message}") from None
    try:
        profile = dataclasses.replace(base, **sections)
    except ProfileError as exc:
        raise ProfileError(f"{reader.origin}: the script's values do not form a valid "
                           f"profile: {exc.message}") from None
    return profile.with_colour(colour)
