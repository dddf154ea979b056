"""The TOML form of a profile: parsing and validating it, writing it (with comments), and
replacing one section of an existing file in place."""

from __future__ import annotations

import dataclasses
import os
import sys
from pathlib import Path
from typing import Any

from balloon_cli.errors import ProfileError
from balloon_cli.fsio import atomic_write_text
from balloon_cli.profile.checks import check_bool, fail, matrix2
from balloon_cli.profile.colour import (Background, Colour, Component, Source, Target,
                                        check_target_name, default_target_name)
from balloon_cli.profile.model import Profile
from balloon_cli.profile.sections import (SCHEMA_VERSION, Camera, Detector, Gains, Output,
                                          ProfileInfo, Tracker, Uart)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

_SECTIONS = {"profile": ProfileInfo, "colour": Colour, "camera": Camera, "detector": Detector,
             "tracker": Tracker, "output": Output}


def _build(cls: type, section: str, table: Any) -> Any:
    if not isinstance(table, dict):
        fail(section, table, "must be a table")
    names = [f.name for f in dataclasses.fields(cls)]
    if cls is Colour:
        names = [n for n in names if n != "given_precision"] + ["precision", "precision_given"]
    unknown = sorted(set(table) - set(names))
    if unknown:
        raise ProfileError(f"unknown key {section}.{unknown[0]}",
                           hint="valid keys: " + ", ".join(names))
    kwargs = dict(table)
    if cls is Colour:
        # precision is derived (recomputed from covariance + epsilon), unless precision_given
        given = kwargs.pop("precision_given", False)
        precision = kwargs.pop("precision", None)
        check_bool("colour.precision_given", given)
        if given:
            if precision is None:
                raise ProfileError("missing key colour.precision",
                                   hint="precision_given = true needs precision = [[..], [..]]")
            kwargs["given_precision"] = matrix2("colour.precision", precision)
        missing = [k for k in ("mean", "covariance") if k not in kwargs]
        if missing:
            raise ProfileError(f"missing key colour.{missing[0]}",
                               hint="refit the colour model with balloon fit")
        kwargs["sources"] = _build_sources("colour.sources", kwargs.get("sources", []))
        if isinstance(kwargs["mean"], list):
            kwargs["mean"] = tuple(kwargs["mean"])
        kwargs["components"] = _build_components("colour.components",
                                                 kwargs.get("components", []))
        if "background" in kwargs:
            kwargs["background"] = _build(Background, "colour.background", kwargs["background"])
    if cls is Background:
        if "components" not in kwargs:
            raise ProfileError("missing key colour.background.components",
                               hint="refit with balloon fit ... --background FILE")
        kwargs["components"] = _build_components("colour.background.components",
                                                 kwargs["components"])
        kwargs["sources"] = _build_sources("colour.background.sources",
                                           kwargs.get("sources", []))
    if cls is Component:
        for k in ("weight", "mean", "covariance"):
            if k not in kwargs:
                raise ProfileError(f"missing key {section}.{k}",
                                   hint="each component needs weight, mean and covariance")
    if cls is Camera and "gains" in kwargs:
        kwargs["gains"] = _build(Gains, "camera.gains", kwargs["gains"])
    if cls is Output and "uart" in kwargs:
        kwargs["uart"] = _build(Uart, "output.uart", kwargs["uart"])
    if cls is ProfileInfo and "name" not in kwargs:
        raise ProfileError("missing key profile.name", hint="add name = \"...\" under [profile]")
    try:
        return cls(**kwargs)
    except TypeError as exc:  # a required field is missing
        raise ProfileError(f"section [{section}] is incomplete: {exc}") from None


def _build_components(section: str, value: Any) -> tuple[Component, ...]:
    if not isinstance(value, list) or not all(isinstance(c, dict) for c in value):
        fail(section, value, "must be an array of {weight, mean, covariance} tables")
    return tuple(_build(Component, section, c) for c in value)


def _build_sources(section: str, value: Any) -> tuple[Source, ...]:
    if not isinstance(value, list) or not all(isinstance(s, dict) for s in value):
        fail(section, value, "must be an array of {file, sha256} tables")
    return tuple(_build(Source, section, s) for s in value)


def _component_dict(c: Component) -> dict[str, Any]:
    return {"weight": c.weight, "mean": list(c.mean),
            "covariance": [list(r) for r in c.covariance]}


def from_dict(data: dict[str, Any]) -> Profile:
    """Build and validate a profile from parsed TOML.

    Raises:
        ProfileError: naming the key, the bad value and what is allowed.
    """
    unknown = sorted(set(data) - set(_SECTIONS))
    if unknown:
        raise ProfileError(f"unknown section [{unknown[0]}]",
                           hint="valid sections: " + ", ".join(_SECTIONS))
    if "profile" not in data:
        raise ProfileError("missing section [profile]", hint="add [profile] with name = \"...\"")
    info = data["profile"]
    if isinstance(info, dict) and isinstance(info.get("schema_version"), int) \
            and info["schema_version"] > SCHEMA_VERSION:
        raise ProfileError(
            f"profile.schema_version = {info['schema_version']} is newer than this balloon "
            f"understands ({SCHEMA_VERSION})", hint="upgrade balloon")
    parts = {name: _build(cls, name, data[name]) for name, cls in _SECTIONS.items()
             if name in data and name != "colour"}
    info = parts["profile"]
    if "colour" in data:
        parts["targets"], parts["active"] = _build_targets(data["colour"], info.name)
    return Profile(**parts)


def _build_targets(table: Any, profile_name: str) -> tuple[tuple[Target, ...], int]:
    """``[colour]``: one model (a target named after the profile), or ``active`` and
    ``[colour.targets.NAME]`` tables."""
    if not isinstance(table, dict):
        fail("colour", table, "must be a table")
    if "targets" not in table:
        if "active" in table:
            raise ProfileError("colour.active needs [colour.targets.NAME] tables",
                               hint="a profile with one model keeps it in [colour] itself")
        return (Target(default_target_name(profile_name), _build(Colour, "colour", table)),), 0
    extra = sorted(set(table) - {"targets", "active"})
    if extra:
        raise ProfileError(f"unknown key colour.{extra[0]} beside [colour.targets]",
                           hint="with several targets [colour] holds only active = \"NAME\"; "
                                "each model is a [colour.targets.NAME] table")
    named = table["targets"]
    if not isinstance(named, dict) or not named:
        fail("colour.targets", named, "must hold one [colour.targets.NAME] table per target")
    targets = []
    for name, model in named.items():
        check_target_name(name)
        targets.append(Target(name, _build(Colour, f"colour.targets.{name}", model)))
    active = table.get("active", targets[0].name)
    index = [t.name for t in targets].index(active) if active in named else -1
    if index < 0:
        fail("colour.active", active, "must name one of the targets: "
             + ", ".join(t.name for t in targets))
    return tuple(targets), index


def to_dict(p: Profile) -> dict[str, Any]:
    """Plain-data form of a profile (what :func:`dump` writes and ``--json`` shows)."""
    out: dict[str, Any] = {"profile": dataclasses.asdict(p.profile)}
    if p.targets:
        if len(p.targets) == 1 and p.targets[0].name == default_target_name(p.name):
            out["colour"] = _colour_dict(p.targets[0].colour)
        else:
            out["colour"] = {"active": p.active_name,
                             "targets": {t.name: _colour_dict(t.colour) for t in p.targets}}
    cam = {k: v for k, v in dataclasses.asdict(p.camera).items() if k != "gains"}
    if p.camera.gains is not None:
        cam["gains"] = dataclasses.asdict(p.camera.gains)
    out["camera"] = cam
    out["detector"] = dataclasses.asdict(p.detector)
    out["tracker"] = dataclasses.asdict(p.tracker)
    if p.output != Output():  # the default (USB only) is not written, so old files stay as they are
        out["output"] = {"usb": p.output.usb}
        if p.output.uart is not None:
            out["output"]["uart"] = dataclasses.asdict(p.output.uart)
    return out


def _colour_dict(c: Colour) -> dict[str, Any]:
    out: dict[str, Any] = {
        "model": c.model,
        "mean": list(c.mean),
        "covariance": [list(r) for r in c.covariance],
        "epsilon": c.epsilon,
        "precision": [list(r) for r in c.precision],
        "n_samples": c.n_samples,
    }
    if c.given_precision is not None:
        out["precision_given"] = True
    if c.l_mean_max:  # 0 (off) is not written, so older files stay as they are
        out["l_mean_max"] = c.l_mean_max
    if c.sources:
        out["sources"] = [dataclasses.asdict(s) for s in c.sources]
    if c.components:
        out["components"] = [_component_dict(k) for k in c.components]
    if c.background is not None:
        bg = c.background
        out["background"] = {"weight": bg.weight, "n_samples": bg.n_samples,
                             "components": [_component_dict(k) for k in bg.components]}
        if bg.sources:
            out["background"]["sources"] = [dataclasses.asdict(s) for s in bg.sources]
    return out


_COMMENTS = {
    "profile": "legacy = true reproduces the seed's quirks exactly; false fixes them.",
    "colour": "2-D Gaussian in LAB A/B. precision = inv(covariance + epsilon*I) is derived: "
              "it is recomputed on load.",
    "colour-given": "2-D Gaussian in LAB A/B. precision_given = true: precision is used as "
                    "written (covariance = inv(precision), for plots).",
    "camera": "framesize: HQVGA (240x160) or QVGA (320x240).",
    "detector": "A cell counts when its confidence > threshold_factor / sensitivity.",
    "tracker": "Constant-velocity Kalman filter, state [x, y, vx, vy].",
    "output": "usb: the text line for balloon monitor; [output.uart]: the robot link "
              "(README, 'The robot link').",
}


def _aot(rows: list[dict[str, Any]]) -> Any:
    import tomlkit  # only to write (it keeps comments); reading uses tomllib

    aot = tomlkit.aot()
    for row in rows:
        aot.append(tomlkit.item(row))
    return aot


def _toml_table(table: dict[str, Any], comment: str | None = None) -> Any:
    """A tomlkit table: nested dicts become sub-tables, lists of dicts arrays of tables."""
    import tomlkit  # only to write (it keeps comments); reading uses tomllib

    t = tomlkit.table()
    if comment:
        t.add(tomlkit.comment(comment))
    for key, value in table.items():
        if isinstance(value, dict):
            t.add(key, _toml_table(value))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            t.add(key, _aot(value))
        else:
            t.add(key, value)
    return t


def dumps(p: Profile) -> str:
    """Render a profile as TOML text."""
    import tomlkit  # only to write (it keeps comments); reading uses tomllib

    doc = tomlkit.document()
    doc.add(tomlkit.comment(f"balloon profile {p.name!r}; edit with care, or let balloon write it."))
    given = any(t.colour.given_precision is not None for t in p.targets)
    for section, table in to_dict(p).items():
        key = "colour-given" if section == "colour" and given else section
        doc.add(section, _toml_table(table, _COMMENTS[key]))
    return tomlkit.dumps(doc)


def loads(text: str, *, origin: str = "<string>") -> Profile:
    """Parse and validate TOML text.

    Raises:
        ProfileError: on a TOML syntax error (with line and column) or a validation failure.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{origin}: not valid TOML: {exc}") from None
    try:
        return from_dict(data)
    except ProfileError as exc:
        raise ProfileError(f"{origin}: {exc.message}", hint=exc.hint) from None


def load(path: str | os.PathLike[str]) -> Profile:
    """Read and validate a profile file."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ProfileError(f"profile {path} not found",
                           hint="create one with: balloon fit SAMPLES.csv -o NAME") from None
    except OSError as exc:
        raise ProfileError(f"cannot read profile {path}: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProfileError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    return loads(text, origin=str(path))


def dump(p: Profile, path: str | os.PathLike[str]) -> None:
    """Write a profile atomically: a failed write never damages an existing file."""
    atomic_write_text(path, dumps(p))


def replace_section_text(text: str, p: Profile, section: str, *, origin: str = "<string>") -> str:
    """Replace one section of an existing profile's TOML text, keeping the rest as written.

    Comments and layout of the other sections survive (tomlkit edits the document in place).
    The result is validated before it is returned.

    Args:
        text: the existing profile's TOML.
        p: a profile holding the new value of `section`.
        section: the section to replace, e.g. ``colour``.
    """
    import tomlkit  # only to write (it keeps comments); reading uses tomllib

    if section not in _SECTIONS:
        raise ValueError(f"unknown section {section!r}")
    try:
        doc = tomlkit.parse(text)
    except Exception as exc:  # tomlkit raises its own ParseError subclasses
        raise ProfileError(f"{origin}: not valid TOML: {exc}") from None
    fresh = tomlkit.parse(dumps(p))
    if section in fresh:
        doc[section] = fresh[section]
    elif section in doc:
        del doc[section]
    out = tomlkit.dumps(doc)
    loads(out, origin=origin)
    return out
