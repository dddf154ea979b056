"""`balloon profile set P KEY=VALUE...`: change single values of a profile, validated.

A KEY is a dotted path into the profile's sections as the file spells them
(``detector.sensitivity``, ``output.uart.baud``, ``colour.active``, ``profile.legacy``); a
VALUE is a TOML value (``2.5``, ``true``, ``"QVGA"``; a bare word is taken as a string).
``output.uart=on`` adds the robot link with its defaults, ``output.uart=off`` removes it.
Colour models are not edited here (``balloon fit`` makes them), except which target is
``colour.active`` and a target's L ceiling (``colour.l_mean_max``, or
``colour.targets.NAME.l_mean_max``; 0 = off). The whole profile is validated before anything is written, and only the
sections that changed are rewritten (comments elsewhere survive).

Example:
    >>> p2 = set_keys(p, ["output.uart=on", "output.uart.baud=921600"])   # doctest: +SKIP
"""

from __future__ import annotations

import copy
import sys
from collections.abc import Sequence
from typing import Any

from balloon_cli import profile as profiles
from balloon_cli.errors import ProfileError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Sections whose scalar keys `set` may change (colour: only ``active`` and ``l_mean_max``).
EDITABLE = ("profile", "camera", "detector", "tracker", "output")


def parse_value(text: str) -> Any:
    """A TOML value (``2.5``, ``true``, ``"x"``, ``[1, 2]``); anything else is a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _assignment(item: str) -> tuple[list[str], str]:
    key, sep, value = item.partition("=")
    path = [k.strip() for k in key.strip().split(".")]
    if not sep or len(path) < 2 or not all(path):
        raise ProfileError(f"cannot read {item!r}: expected KEY=VALUE with a dotted KEY",
                           hint="e.g. detector.sensitivity=2.5 or output.uart.baud=921600")
    return path, value.strip()


def set_keys(p: profiles.Profile, assignments: Sequence[str]) -> tuple[profiles.Profile, set[str]]:
    """`p` with the assignments applied, validated; and the sections they changed.

    Raises:
        ProfileError: an unknown key (naming the valid ones), a colour key, or a value the
            profile refuses (its own message).
    """
    data = copy.deepcopy(profiles.to_dict(p))
    changed: set[str] = set()
    for item in assignments:
        path, raw = _assignment(item)
        section = path[0]
        changed.add(section)
        if path == ["output", "uart"]:
            if raw.lower() not in ("on", "off", "true", "false"):
                raise ProfileError(f"output.uart = {raw!r}: use on or off",
                                   hint="then output.uart.baud=... to change its settings")
            out = data.setdefault("output", {"usb": True})
            if raw.lower() in ("on", "true"):
                out.setdefault("uart", {})
            else:
                out.pop("uart", None)
            continue
        if section == "colour" and path[-1] == "l_mean_max" and len(path) in (2, 4):
            _colour_table(data, path)["l_mean_max"] = parse_value(raw)
            continue
        if section == "colour":
            if path != ["colour", "active"]:
                raise ProfileError(f"{'.'.join(path)} cannot be set: colour models come from "
                                   "balloon fit", hint="colour.active=NAME picks the target "
                                                       "main.py starts with; colour.l_mean_max"
                                                       "=N sets its L ceiling (0 = off)")
            if "targets" not in data.get("colour", {}):
                raise ProfileError("colour.active needs a profile with several targets",
                                   hint="add one: balloon fit SAMPLES --target NAME -o PROFILE")
            data["colour"]["active"] = parse_value(raw)
            continue
        if section not in EDITABLE:
            raise ProfileError(f"unknown section {section!r} in {'.'.join(path)}",
                               hint="sections: " + ", ".join(EDITABLE + ("colour",)))
        table = data.setdefault(section, {})
        for part in path[1:-1]:
            if part not in table and (section, part) == ("output", "uart"):
                raise ProfileError("output.uart is off", hint="set output.uart=on first")
            if not isinstance(table.get(part), dict):
                raise ProfileError(f"unknown key {'.'.join(path)}",
                                   hint="valid keys: " + ", ".join(_scalars(section, table)))
            table = table[part]
        key = path[-1]
        defaults = _defaults(section, path[1:-1])
        if key not in table and key not in defaults:
            raise ProfileError(f"unknown key {'.'.join(path)}",
                               hint="valid keys: " + ", ".join(sorted(defaults or table)))
        table[key] = parse_value(raw)
    return profiles.from_dict(data), changed


def _colour_table(data: dict[str, Any], path: list[str]) -> dict[str, Any]:
    """The target table `path` names: ``colour.l_mean_max`` (the only or the active
    target) or ``colour.targets.NAME.l_mean_max``."""
    colour = data.get("colour")
    if colour is None:
        raise ProfileError("the profile has no colour model yet", hint="fit one: balloon fit")
    targets = colour.get("targets")
    if len(path) == 2:
        return colour if targets is None else targets[colour["active"]]
    if path[1] != "targets" or targets is None or path[2] not in targets:
        names = ", ".join(sorted(targets or {})) or "none (one target: colour.l_mean_max)"
        raise ProfileError(f"unknown key {'.'.join(path)}", hint=f"targets: {names}")
    return targets[path[2]]


def _defaults(section: str, inner: list[str]) -> dict[str, Any]:
    import dataclasses

    cls = {"profile": profiles.ProfileInfo, "camera": profiles.Camera,
           "detector": profiles.Detector, "tracker": profiles.Tracker,
           "output": profiles.Output}[section]
    if inner == ["uart"]:
        cls = profiles.Uart
    elif inner == ["gains"]:
        cls = profiles.Gains
    return {f.name: None for f in dataclasses.fields(cls)
            if f.name not in ("uart", "gains")}


def _scalars(section: str, table: dict[str, Any]) -> list[str]:
    return sorted(k for k, v in table.items() if not isinstance(v, dict))


def set_file(path, assignments: Sequence[str]) -> profiles.Profile:
    """Apply `assignments` to the profile file at `path` and write it back atomically.

    Raises:
        ProfileError: see :func:`set_keys`; nothing is written then.
    """
    from pathlib import Path

    from balloon_cli.fsio import atomic_write_text

    path = Path(path)
    old = profiles.load(path)
    text = path.read_text(encoding="utf-8")
    try:
        new, changed = set_keys(old, assignments)
    except ProfileError as exc:
        raise ProfileError(f"{path}: {exc.message}", hint=exc.hint) from None
    for section in sorted(changed):
        text = profiles.replace_section_text(text, new, section, origin=str(path))
    text = text.rstrip("\n") + "\n"
    if profiles.loads(text, origin=str(path)) != new:  # pragma: no cover - a bug guard
        raise ProfileError(f"internal error: {path} would not read back as set")
    atomic_write_text(path, text)
    return new
